"""The command line a person reads: help with defaults and units, --version, suggestions.

Everything runs ``python -m quadsym.cli`` in a subprocess (the path a user takes), except
the walk over every option of every parser, which reads the parser the command builds.
"""
import argparse
import re
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from quadsym.cli import build_parser
from quadsym.flags import DeprecatedFlag
from quadsym.params import ControllerConfig, Gains, Scenario

try:
    import tomllib
except ModuleNotFoundError:     # Python 3.10
    tomllib = None

ROOT = Path(__file__).resolve().parents[1]
#: A unit as a numeric option's help states it: ", Hz", ", m/s^2 (default ...)", "seconds"...
UNIT = re.compile(r", (Hz|rad/s|m/s\^2|m/s|rad|N m|1/s|kg|s|m|dimensionless)(?=[ ;,)]|$)"
                  r"|\b(seconds|fraction of)\b")
#: Every subcommand, as the parser the command builds has them (plugins included).
COMMANDS = tuple(next(a for a in build_parser()._actions
                      if isinstance(a, argparse._SubParsersAction)).choices)


def run(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", *args], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, action.choices


@pytest.mark.parametrize("command", COMMANDS)
def test_every_option_has_help_with_its_default_and_unit(command):
    sub = _subparsers()[1][command]
    for a in sub._actions:
        if isinstance(a, (argparse._HelpAction, argparse._VersionAction, DeprecatedFlag)):
            continue                    # an old spelling is hidden; its new flag is checked
        flag = a.option_strings[0] if a.option_strings else a.dest
        assert a.help and a.help is not argparse.SUPPRESS, f"{command} {flag} has no help"
        text = a.help % {"default": a.default} if "%(default)" in a.help else a.help
        if a.required:
            assert "required" in text, (command, flag, text)
        elif isinstance(a, argparse._StoreTrueAction):
            assert "default off" in text or "default: plots on" in text, (command, flag, text)
        else:
            assert "default" in text, (command, flag, text)
            if a.default is not None and not a.choices:
                shown = (" ".join(f"{x:g}" for x in a.default) if isinstance(a.default, tuple)
                         else f"{a.default:g}" if isinstance(a.default, float) else str(a.default))
                assert f"default {shown}" in text, (command, flag, text)
        if a.type in (float,) or getattr(a.type, "__name__", "") == "positive_float":
            assert UNIT.search(text), f"{command} {flag}: no unit in {text!r}"


def test_help_shows_the_dataclass_defaults_and_units():
    """`quadsym simulate --help` etc. print the values of quadsym.params, with units."""
    res = run("simulate", "--help")
    assert res.returncode == 0, res.stderr
    text = " ".join(res.stdout.split())
    rate, dur = ControllerConfig().rate_hz, Scenario().duration
    assert f"--rate RATE controller sample rate (zero-order hold), Hz (default {rate:g})" in text
    assert f"--duration DURATION simulated time, s (default {dur:g})" in text
    assert f"(default {ControllerConfig().omega_d})" in text and "(default none)" in text
    res = run("lyapunov", "--help")
    text = " ".join(res.stdout.split())
    g = Gains()
    assert "m/s^2 (default " + " ".join(f"{k:g}" for k in g.K_p) + ")" in text
    assert "m/s^2 (default " + " ".join(f"{k:g}" for k in g.K_d) + ")" in text
    assert f"attitude gain beta_2 of (32), 1/s for r = 0 (default {g.beta_2:g})" in text
    assert "dimensionless (default -2/7)" in text and g.r == -2 / 7     # a fraction, as printed
    # and the paper's numbers themselves (an oracle independent of the dataclass)
    assert "Hz (default 1000)" in text and "(default 4.2 4.5 4.5)" in text and "(default 0.75)" in text


def test_version_is_the_installed_one():
    res = run("--version")
    assert res.returncode == 0 and res.stderr == ""
    assert res.stdout.strip() == f"quadsym {version('quadsym')}"
    if tomllib is not None:
        project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
        assert res.stdout.strip() == f"quadsym {project['version']}"


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--ratee", "5", "--out", "x.csv"],
     "unrecognized arguments: --ratee 5 (did you mean --rate?)"),
    (["simulate", "--duraton=3", "--out", "x.csv"],
     "unrecognized arguments: --duraton=3 (did you mean --duration?)"),
    (["lyapunov", "--K-P", "1", "2", "3", "--out-dir", "d"], "(did you mean --K-p?)"),
    (["export-c", "--out-dir", "d", "--precison", "float"], "(did you mean --precision?)"),
    (["simulat", "--out", "x.csv"], "invalid choice: 'simulat'"),
    (["simulat", "--out", "x.csv"], "(did you mean 'simulate'?)"),
    (["linearise", "--out-dir", "d"], "(did you mean 'linearize'?)"),
    (["simulate", "--controller", "fft", "--out", "x.csv"], "(did you mean 'ft'?)"),
    (["simulate", "--omega-d", "filtr", "--out", "x.csv"], "(did you mean 'filter'?)"),
    (["simulate", "--disturbance", "torq", "--out", "x.csv"], "(did you mean 'torque'?)"),
    (["simulate", "--zzz", "--out", "x.csv"], "unrecognized arguments: --zzz"),
])
def test_unknown_flag_or_command_suggests_the_nearest_in_one_line(args, needle, tmp_path):
    res = run(*args, cwd=tmp_path)
    assert res.returncode == 2, res
    assert res.stdout == "" and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert needle in res.stderr, res.stderr
    assert not list(tmp_path.iterdir())           # nothing was written
    if "--zzz" in args:
        assert "did you mean" not in res.stderr   # no suggestion when nothing is close


def test_bad_flag_values_name_the_flag_in_one_line(tmp_path):
    res = run("simulate", "--rate", "nan", "--out", "x.csv", cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "argument --rate: 'nan' must be a finite number > 0" in res.stderr
    res = run("lyapunov", "--K-p", "1", "2", "--out-dir", "d", cwd=tmp_path)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "argument --K-p: expected 3 arguments" in res.stderr


def test_the_command_list_is_every_command():
    assert set(COMMANDS) == {"simulate", "reproduce", "campaign", "export-c", "sil", "lyapunov",
                             "linearize", "precision", "params"}


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_says_what_it_does_writes_and_costs_with_an_example(command):
    from quadsym.command_docs import COMMANDS as DOCS
    res = run(command, "--help")
    assert res.returncode == 0, res.stderr
    text = res.stdout
    what, writes, cost, example = DOCS[command]
    flat = " ".join(text.split())
    assert " ".join(what.split()) in flat and " ".join(cost.split()) in flat
    assert re.search(r"\b(Writes|writes|Prints|print)\b", writes)
    assert f"example:\n  {example}\n" in text
    assert example.startswith(f"quadsym {command}")


def test_bare_quadsym_shows_the_commands_not_one_error_line():
    res = run()
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.startswith("usage: quadsym") and "first steps:" in res.stderr
    for command in COMMANDS:
        assert f"    {command} " in res.stderr, command


def test_top_level_help_says_what_quadsym_is():
    res = run("--help")
    assert res.returncode == 0
    assert "The quadrotor and the two hovering controllers of Zhu, Du, Cheng & Chu" in res.stdout
    assert "The ``quadsym`` command" not in res.stdout


def test_campaign_help_lists_every_knob_with_its_unit_and_meaning():
    from quadsym.campaign.spec import KNOBS
    res = run("campaign", "--help")
    assert res.returncode == 0
    flat = " ".join(res.stdout.split())
    for k, (unit, _, meaning) in KNOBS.items():
        assert f"{k} ({unit}" in flat and " ".join(meaning.split()) in flat, k


@pytest.mark.parametrize("value,ok", [("-2/7", True), ("-0.25", True), ("-1e-1", True),
                                      ("-1/0", False), ("abc", False)])
def test_exponents_are_taken_as_fractions(tmp_path, value, ok):
    """--r -2/7 and --r=-2/7 (the paper writes exponents as fractions); --help after the
    flag ends the parse once the value is taken, so nothing runs."""
    for argv in (["--r", value], [f"--r={value}"]):
        res = run("lyapunov", *argv, "--out-dir", "d", "--help", cwd=tmp_path)
        if ok:
            assert res.returncode == 0, res.stderr
        else:
            assert res.returncode == 2 and "must be a number or a fraction p/q" in res.stderr, res.stderr


def test_help_and_version_import_neither_casadi_nor_numpy():
    """The user's path: `quadsym --version`, `quadsym --help` and every command's `--help`
    run without loading the numerical stack (a subprocess each)."""
    light = ["--version", "--help"] + [f"{c} --help" for c in COMMANDS]
    code = ("import sys, runpy\n"
            "sys.argv = ['quadsym'] + sys.argv[1:]\n"
            "try:\n    runpy.run_module('quadsym.cli', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "print([m for m in ('casadi', 'numpy') if m in sys.modules], file=sys.stderr)")
    for words in light:
        res = subprocess.run([sys.executable, "-c", code, *words.split()], capture_output=True,
                             text=True, timeout=120)
        assert res.stderr.strip().splitlines()[-1] == "[]", (words, res.stderr[-500:])
        assert res.stdout.strip(), words                  # the help or the version was printed
    # a command that runs still loads only its own plugin
    res = subprocess.run([sys.executable, "-c", code.replace("'casadi', 'numpy'", "'quadsym.campaign.command', 'quadsym_codegen.cli'"),
                          "lyapunov", "--help"], capture_output=True, text=True, timeout=120)
    assert res.stderr.strip().splitlines()[-1] == "[]"


@pytest.mark.parametrize("args,old,new,last", [
    (["linearize", "--samples", "2", "--step", "5", "--out-dir", "d"], "--samples", "--operating-points",
     "LinearizeSettings.step = 5.0 m must be in (0, 1]"),
    (["lyapunov", "--samples", "4000", "--beta-2", "-1", "--out-dir", "d"], "--samples",
     "--states-per-domain", "beta_2"),
    (["lyapunov", "--attitude-law", "hybrid", "--beta-2", "-1", "--out-dir", "d"], "--attitude-law",
     "--check-hybrid-law", "beta_2"),
    (["reproduce", "--band", "0.05", "--duration", "10", "--out-dir", "d"], "--band", "--relative-band",
     "must be > 10 s"),
])
def test_an_old_flag_spelling_works_for_one_release_and_says_its_new_name(tmp_path, args, old, new, last):
    """One name is one quantity in one unit: reproduce's fraction --band is --relative-band
    (campaign's --band stays metres), lyapunov's --samples (states per domain) and
    linearize's (operating points) have their own names, lyapunov's "also check the hybrid
    law" is --check-hybrid-law.  The old spellings still run, with one line saying so."""
    res = run(*args, cwd=tmp_path)
    lines = res.stderr.strip().splitlines()
    assert res.returncode == 2 and len(lines) == 2, res.stderr
    assert f"{old} is deprecated, use {new}" in lines[0]
    assert last in lines[1]
    assert not (tmp_path / "d").exists()


def test_the_old_spellings_set_the_new_settings():
    p = build_parser()
    assert p.parse_args(["linearize", "--samples", "7", "--out-dir", "d"]).operating_points == 7
    assert p.parse_args(["lyapunov", "--samples", "4000", "--out-dir", "d"]).samples == 4000
    assert p.parse_args(["lyapunov", "--attitude-law", "hybrid", "--out-dir", "d"]).check_hybrid_law is True
    assert p.parse_args(["lyapunov", "--attitude-law", "paper", "--out-dir", "d"]).check_hybrid_law is False
    assert p.parse_args(["lyapunov", "--out-dir", "d"]).check_hybrid_law is False
    assert p.parse_args(["reproduce", "--band", "0.05", "--out-dir", "d"]).band == 0.05
    assert p.parse_args(["reproduce", "--out-dir", "d"]).band == 0.02


def test_an_old_spelling_is_never_suggested_and_paper_asks_for_nothing(tmp_path):
    """A misspelt flag is matched against the current flags only; lyapunov's old
    ``--attitude-law paper`` asked for nothing, so it leaves --check-hybrid-law as given."""
    res = run("reproduce", "--out-dir", "d", "--bnd", "0.1", cwd=tmp_path)
    assert res.returncode == 2 and "did you mean --band" not in res.stderr, res.stderr
    res = run("reproduce", "--out-dir", "d", "--relative-bnd", "0.1", cwd=tmp_path)
    assert res.returncode == 2 and "did you mean --relative-band?" in res.stderr, res.stderr
    p = build_parser()
    assert p.parse_args(["lyapunov", "--check-hybrid-law", "--attitude-law", "paper",
                         "--out-dir", "d"]).check_hybrid_law is True
    res = run("lyapunov", "--attitude-law", "paper", "--beta-2", "-1", "--out-dir", "d", cwd=tmp_path)
    assert "--attitude-law is deprecated, drop it" in res.stderr.splitlines()[0], res.stderr


def test_a_settings_rule_is_checked_when_the_flag_is_parsed(tmp_path):
    res = run("lyapunov", "--local-eps", "2", "--out-dir", "d", cwd=tmp_path)
    assert res.returncode == 2 and "--local-eps: '2' must be a number in (0, 1)" in res.stderr, res.stderr
