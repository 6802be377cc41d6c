"""The documentation: the Sphinx site (guide pages + API reference) builds with warnings as
errors, every Markdown table renders whole, every relative link resolves, the README stays a
short guide, and nothing points to the notes files that no longer exist."""
import re
import subprocess
import sys
from pathlib import Path

import pytest
from markdown_it import MarkdownIt

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
GUIDE_PAGES = ("paper_notes", "simulation", "c_export", "analysis", "campaigns", "attitude_law",
               "performance")
#: Modules of the public API that the reference must document (docs/api.rst).
API_MODULES = ("quadsym.params", "quadsym.simulation", "quadsym.controller", "quadsym.model",
               "quadsym.quaternion", "quadsym.position_control", "quadsym.desired_attitude",
               "quadsym.attitude_control", "quadsym.omega_d", "quadsym.metrics", "quadsym.theta",
               "quadsym.horizon")
#: The set-up commands of the README, word for word (CI runs the last one).
SETUP_COMMANDS = ("python3 -m pip install -e '.[test]'", "quadsym reproduce --out-dir out/",
                  "python3 -m pytest -q")


def markdown_files():
    return [ROOT / "README.md"] + sorted(DOCS.glob("*.md"))


def _cells(line):
    """Cells of one GFM table row as written: split on '|' not escaped by a backslash."""
    s = line.strip()
    s = s[1:] if s.startswith("|") else s
    s = s[:-1] if s.endswith("|") and not s.endswith("\\|") else s
    return re.split(r"(?<!\\)\|", s)


def table_defects(text):
    """(first line, message) for every table that does not render with all its rows and cells.

    Parsed as CommonMark + GFM tables (markdown-it-py, the parser of MyST and of the reports
    test): a row with more cells than its header loses them silently, one with fewer renders
    empty cells, and a line that breaks the table loses the rows after it."""
    md = MarkdownIt("commonmark").enable("table")
    tokens = md.parse(text)
    lines = text.splitlines()
    defects = []
    covered = set()     # lines that are parsed as a table or as code
    for tok in tokens:
        if tok.map and tok.type in ("table_open", "fence", "code_block"):
            covered.update(range(*tok.map))
    for n, ln in enumerate(lines):
        if n not in covered and ln.strip().startswith("|") and ln.strip().endswith("|"):
            defects.append((n + 1, f"written as a table row but not rendered as one: {ln}"))
    for i, tok in enumerate(tokens):
        if tok.type != "table_open":
            continue
        start, end = tok.map
        src = [ln for ln in lines[start:end] if ln.strip()]
        header = len(_cells(src[0]))
        for k, ln in enumerate(src):
            if len(_cells(ln)) != header:
                defects.append((start + 1, f"row {k} has {len(_cells(ln))} cells, header {header}: {ln}"))
        depth, rows = 0, 0
        for t in tokens[i:]:
            depth += t.nesting if t.type.startswith("table") else 0
            rows += t.type == "tr_open"
            if t.type == "table_close" and depth == 0:
                break
        if rows != len(src) - 1:
            defects.append((start + 1, f"{rows} rows rendered, {len(src) - 1} written"))
    return defects


def test_table_check_catches_a_broken_table():
    """The negative control: an unescaped |x| in a cell, and a missing cell, are both found."""
    good = "| a | b |\n|---|---|\n| `\\|x\\|` | 2 |\n"
    assert table_defects(good) == []
    assert table_defects("| a | b |\n|---|---|\n| |x| | 2 |\n")        # 4 cells, header 2
    assert table_defects("| a | b | c |\n|---|---|---|\n| 1 | 2 |\n")   # 2 cells, header 3
    assert table_defects("| a | |b| |\n|---|---|\n| 1 | 2 |\n")        # no table at all


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: p.name)
def test_every_markdown_table_renders_whole(path):
    assert table_defects(path.read_text()) == []


def heading_anchors(text):
    """The anchors GitHub gives the headings of a Markdown text (MyST makes the same ones,
    normalising '_' to '-' in its HTML ids, and Sphinx resolves both)."""
    md = MarkdownIt("commonmark").enable("table")
    tokens = md.parse(text)
    anchors = set()
    for tok, nxt in zip(tokens, tokens[1:]):
        if tok.type == "heading_open":
            title = re.sub(r"[`*]", "", nxt.content).strip().lower()
            anchors.add(re.sub(r"[^\w\- ]", "", title).replace(" ", "-"))
    return anchors


@pytest.mark.parametrize("path", markdown_files(), ids=lambda p: p.name)
def test_every_relative_link_resolves(path):
    md = MarkdownIt("commonmark").enable("table")
    links = []
    for tok in md.parse(path.read_text()):
        for child in tok.children or ():
            if child.type == "link_open":
                links.append(child.attrs["href"])
    assert links or path.name != "README.md"
    for href in links:
        if re.match(r"[a-z]+:", href) or href.startswith("#"):
            continue
        file, _, anchor = href.partition("#")
        target = (path.parent / file).resolve()
        assert target.exists(), f"{path.name} links to {href}, which does not exist"
        if anchor and target.suffix == ".md":
            assert anchor in heading_anchors(target.read_text()), f"{path.name}: no heading {href}"


def test_readme_is_a_short_guide_with_the_setup_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 300
    for cmd in SETUP_COMMANDS:
        assert re.search(rf"^{re.escape(cmd)}(\s|$)", text, re.M), f"README lacks `{cmd}`"
    for page in GUIDE_PAGES:
        assert f"docs/{page}.md" in text, f"README does not link docs/{page}.md"
    assert "## Guarantees" in text


def test_nothing_refers_to_the_removed_notes_files():
    names = ("NOTES" + ".md", "CAMPAIGN_" + "NOTES")
    hits = []
    for path in ROOT.rglob("*"):
        if (not path.is_file() or ".git" in path.parts or "egg-info" in str(path)
                or path.suffix not in (".py", ".md", ".rst", ".c", ".h", ".in", ".toml", ".txt")):
            continue
        text = path.read_text(errors="replace")
        hits += [f"{path.relative_to(ROOT)}: {n}" for n in names if n in text]
    assert hits == []


@pytest.mark.slow
def test_sphinx_builds_the_guide_and_api_reference_without_warnings(tmp_path):
    """``sphinx-build -W``, run as CI runs it (a subprocess of this interpreter)."""
    out = tmp_path / "html"
    run = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html",
                          str(DOCS), str(out), "-d", str(tmp_path / "doctrees")],
                         capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert run.returncode == 0, run.stderr[-4000:]
    for page in GUIDE_PAGES:
        assert (out / f"{page}.html").exists(), page
    api = (out / "api.html").read_text()
    for module in API_MODULES:
        assert f'id="module-{module}"' in api, f"{module} is not in the API reference"
    # a function of each kind is rendered with its signature and its numpydoc sections
    for name in ("quadsym.simulation.simulate", "quadsym.position_control.position_control",
                 "quadsym.attitude_control.attitude_control", "quadsym.params.Params",
                 "quadsym.controller.Controller"):
        assert f'id="{name}"' in api, f"{name} is not documented"
    assert "Parameters" in api


def _synopses(text):
    """{command: set of flags} of every ``quadsym CMD ...`` line (with its continuation
    lines) inside the fenced blocks of a Markdown text."""
    import re
    out = {}
    for block in re.findall(r"```[a-z]*\n(.*?)```", text, re.S):
        lines = block.splitlines()
        i = 0
        while i < len(lines):
            m = re.match(r"\s*quadsym ([a-z-]+)(.*)", lines[i])
            if not m:
                i += 1
                continue
            cmd, rest = m.group(1), m.group(2)
            while rest.rstrip().endswith("\\") and i + 1 < len(lines):
                i += 1
                rest += " " + lines[i]
            rest = rest.split("#")[0]
            out.setdefault(cmd, set()).update(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*|-n)(?![\w-])", rest))
            i += 1
    return out


def _parser_flags():
    import argparse
    from quadsym.cli import build_parser
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))

    from quadsym.flags import DeprecatedFlag

    def flags(p):               # a command's flags, and those of its own subcommands (params);
        # an old spelling kept for one release is not documented
        out = {o for a in p._actions for o in a.option_strings
               if o not in ("-h", "--help") and not isinstance(a, DeprecatedFlag)}
        for a in p._actions:
            if isinstance(a, argparse._SubParsersAction):
                for q in a.choices.values():
                    out |= flags(q)
        return out
    return {name: flags(p) for name, p in sub.choices.items()}


def test_every_flag_in_a_synopsis_exists():
    """No synopsis in the README or docs/ names a flag the command does not have."""
    flags = _parser_flags()
    for path in markdown_files():
        for cmd, used in _synopses(path.read_text()).items():
            if cmd not in flags:
                continue                      # e.g. `quadsym params list` is a sub-subcommand
            assert used <= flags[cmd], (path.name, cmd, sorted(used - flags[cmd]))


def test_the_simulation_guide_synopsis_is_complete():
    """docs/simulation.md gives the full synopsis of simulate and reproduce."""
    flags = _parser_flags()
    syn = _synopses((DOCS / "simulation.md").read_text())
    for cmd in ("simulate", "reproduce"):
        assert syn[cmd] == flags[cmd], (cmd, sorted(flags[cmd] - syn[cmd]), sorted(syn[cmd] - flags[cmd]))
