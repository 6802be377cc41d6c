"""quadsym.report, and every Markdown report the commands write, rendered by markdown-it-py.

The commands run as a user runs them (``python -m quadsym.cli ...`` in subprocesses, small
sizes); every ``.md`` they write is parsed by a CommonMark + GFM-tables parser and every
table must render all its rows, and in every row as many cells as its source row has
(unescaped pipes) and as its header has.  An unescaped ``|`` in a cell, the bug of issue
10, splits or drops a row and fails here.
"""
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from markdown_it import MarkdownIt

from quadsym.report import escape_cell, fmt, json_text, md_table, to_jsonable

_PIPE = re.compile(r"(?<!\\)\|")


def table_problems(text):
    """Every way the tables of ``text`` do not render whole (empty list: all fine)."""
    lines = text.split("\n")
    tokens = MarkdownIt("commonmark").enable("table").parse(text)
    problems, covered = [], set()
    i = 0
    while i < len(tokens):
        if tokens[i].type != "table_open":
            i += 1
            continue
        start, end = tokens[i].map
        covered.update(range(start, end))
        rows, cells = [], None
        j = i + 1
        while tokens[j].type != "table_close":
            t = tokens[j]
            if t.type == "tr_open":
                cells = 0
            elif t.type in ("th_open", "td_open"):
                cells += 1
            elif t.type == "tr_close":
                rows.append(cells)
            j += 1
        source = [ln for k, ln in enumerate(lines[start:end]) if k != 1]   # no delimiter row
        if len(rows) != len(source):
            problems.append(f"table at line {start + 1}: {len(source)} source rows, "
                            f"{len(rows)} rendered")
        for k, (src, n) in enumerate(zip(source, rows)):
            want = len(_PIPE.findall(src)) - 1
            if n != want or n != rows[0]:
                problems.append(f"line {start + 1 + k + (k > 0)}: {want} source cells, {n} "
                                f"rendered, header {rows[0]}: {src!r}")
        i = j + 1
    for k, ln in enumerate(lines):      # a table that did not render at all
        if ln.lstrip().startswith("|") and k not in covered:
            problems.append(f"line {k + 1} looks like a table row but renders as text: {ln!r}")
    return problems


# ---- the policies, against hand-written values -------------------------------------------

@pytest.mark.parametrize("value, kw, text", [
    (2.1430000000000002, {}, "2.143"),
    (0.1 + 0.2, {}, "0.3"),
    (123456.789, {}, "1.235e5"),
    (1.5e-05, {"sig": 2}, "1.5e-5"),
    (3.5239999, {"decimals": 3}, "3.524"),
    (65.62307692307693, {"unit": "deg"}, "65.62 deg"),
    (float("inf"), {}, "inf"),
    (-math.inf, {}, "-inf"),
    (float("nan"), {}, "nan"),
    (None, {}, "-"),
    (True, {}, "yes"),
    (np.int64(12), {}, "12"),
    (np.float32(0.25), {}, "0.25"),
    (complex(-0.6, 2.4248711305964), {"sig": 6}, "-0.6+2.42487j"),
    (complex(-2.5, -2.95803989), {}, "-2.5-2.958j"),
    ([4.2, 4.5, 4.5], {}, "4.2, 4.5, 4.5"),
])
def test_fmt_rounds_to_what_numbers_mean(value, kw, text):
    assert fmt(value, **kw) == text


@pytest.mark.parametrize("kw, needle", [
    (dict(value="1.0"), "value = '1.0'"),
    (dict(value=1.0, sig=0), "sig = 0 must be an integer >= 1"),
    (dict(value=1.0, sig=True), "sig = True"),
    (dict(value=1.0, decimals=-1), "decimals = -1"),
    (dict(value=1.0, unit=3), "unit = 3"),
])
def test_fmt_rejects_bad_arguments_by_name(kw, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        fmt(**kw)


def test_md_table_escapes_pipes_and_newlines_and_renders_whole():
    t = md_table(["residual |p - p_d| (m)", "note"], [["|x|", "two\nlines"], ["a\\|b", ""]],
                 align=("r", "l"))
    assert t.splitlines()[0] == "| residual \\|p - p_d\\| (m) | note |"
    assert t.splitlines()[1] == "|---:|:---|"
    assert t.splitlines()[2] == "| \\|x\\| | two lines |"
    assert t.splitlines()[3] == "| a\\|b |   |"
    assert table_problems(t) == []
    html = MarkdownIt("commonmark").enable("table").render(t)
    assert html.count("<tr>") == 3 and '<td style="text-align:right">|x|</td>' in html
    # the oracle catches the bug it is here for: an unescaped pipe in a cell
    assert table_problems("| a | b |\n|---|---|\n| |p| | 1 |\n")
    assert table_problems("text\n\n| not | a table |\n")
    assert escape_cell("a|b\nc") == "a\\|b c"


def test_md_table_rejects_ragged_rows_by_name():
    with pytest.raises(ValueError, match=re.escape("rows[1] has 1 cells, must have 2")):
        md_table(["a", "b"], [["1", "2"], ["3"]])
    with pytest.raises(ValueError, match="align"):
        md_table(["a"], [], align=("x",))


def test_json_policy_non_finite_is_null_and_numpy_is_python():
    obj = dict(a=float("inf"), b=[np.float64("nan"), np.int32(3), 1.5], c=np.array([[1.0, -np.inf]]),
               d=complex(1, -2), e=(np.bool_(True), None, "s"), f={1: np.float32(0.5)})
    assert to_jsonable(obj) == dict(a=None, b=[None, 3, 1.5], c=[[1.0, None]], d=[1.0, -2.0],
                                    e=[True, None, "s"], f={"1": 0.5})
    text = json_text(obj)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text)["a"] is None
    with pytest.raises(ValueError, match="cannot write"):
        json_text(dict(x=object()))


# ---- every Markdown report every command writes -----------------------------------------

COMMANDS = {
    "reproduce": ["reproduce", "--duration", "22"],
    "lyapunov_ft": ["lyapunov", "--states-per-domain", "2000", "--starts", "2", "--duration", "3",
                    "--lemma2-duration", "4"],
    "lyapunov_pd": ["lyapunov", "--controller", "pd", "--states-per-domain", "2000", "--starts", "2",
                    "--duration", "3", "--no-plots"],
    "linearize_pd": ["linearize", "--controller", "pd", "--duration", "3"],
    "linearize_ft": ["linearize", "--controller", "ft", "--duration", "4", "--operating-points", "40",
                     "--no-plots"],
}


@pytest.fixture(scope="module")
def reports(tmp_path_factory, shared_reproduce):
    """Run every report-writing command (two at a time) and return {name: out_dir};
    reproduce's is the session's shared run (conftest.shared_reproduce, the same command)."""
    root = tmp_path_factory.mktemp("reports")
    env = dict(os.environ, MPLBACKEND="Agg")
    procs, dirs = {}, {"reproduce": shared_reproduce[0]}
    names = [n for n in COMMANDS if n != "reproduce"]
    for k in range(0, len(names), 2):
        for name in names[k:k + 2]:
            dirs[name] = root / name
            procs[name] = subprocess.Popen(
                [sys.executable, "-m", "quadsym.cli", *COMMANDS[name], "--out-dir", str(dirs[name])],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        for name in names[k:k + 2]:
            out, err = procs[name].communicate(timeout=900)
            # lyapunov exits 1: the paper's gains (and any gains, at e0 = -1 for (51)) refute
            # an inequality (tests/test_analysis_verdicts.py)
            assert procs[name].returncode == (1 if name.startswith("lyapunov") else 0), (name, err[-3000:])
    return dirs


@pytest.mark.parametrize("name", list(COMMANDS))
@pytest.mark.slow
def test_every_markdown_report_renders_every_table_whole(reports, name):
    mds = sorted(Path(reports[name]).glob("*.md"))
    assert mds, name
    n_tables = 0
    for md in mds:
        text = md.read_text()
        assert table_problems(text) == [], md.name
        n_tables += len(re.findall(r"^\|[-:|]+\|$", text, flags=re.M))
        # numbers are rounded: no float repr noise such as 2.1430000000000002 or 16 digits
        assert not re.search(r"\d\.\d{9,}", text), (md.name, re.search(r"\S*\d\.\d{9,}\S*", text))
        assert "NaN" not in text
    assert n_tables >= {"reproduce": 8, "lyapunov_ft": 2, "lyapunov_pd": 1, "linearize_pd": 2,
                        "linearize_ft": 1}[name]
    manifest = json.loads((Path(reports[name]) / "manifest.json").read_text())
    assert sorted(manifest["files"]) == sorted(
        p.name for p in Path(reports[name]).iterdir() if p.name != "manifest.json")


def test_reports_say_when_plots_were_not_written(reports):
    assert "Plots: not written (--no-plots)." in (reports["linearize_ft"] / "linearize.md").read_text()
    assert not list(reports["linearize_ft"].glob("*.png"))
    text = (reports["linearize_pd"] / "linearize.md").read_text()
    assert "Plots: poles_pd.png, bode_pd.png, step_pd.png, disturbance_pd.png." in text
    assert "Plots: not written (--no-plots)." in (reports["lyapunov_pd"] / "lyapunov.md").read_text()


def test_reproduce_disturbance_table_keeps_its_rows(reports):
    # issue 10: "report.md loses its disturbance table when rendered"
    html = MarkdownIt("commonmark").enable("table").render(
        (reports["reproduce"] / "disturbance.md").read_text())
    assert html.count("<tr>") == 1 + 6 and "residual |p - p_d| 10-20 s (m)" in html


def test_linearize_json_writes_infinite_margins_as_null(reports):
    data = json.loads((reports["linearize_pd"] / "linearize.json").read_text())
    gm = {L["input"]: L["gain_margin"] for L in data["loops"]}
    assert gm["T"] is None                  # no phase crossover: infinite, written as null
    assert "| inf |" in (reports["linearize_pd"] / "linearize.md").read_text()
