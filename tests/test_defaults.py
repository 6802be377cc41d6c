"""One home for every default and every choice list, and simulate() reads them.

The homes are the dataclasses of quadsym/params.py (defaults, units) and its choice lists
(CONTROLLERS, OMEGA_D_MODES, DISTURBANCE_MODES), plus INTEGRATORS in
quadsym/structure.py; the command and study defaults of quadsym/defaults.py (the seed, a
study's flight time, reproduce's relative band, ...) and the settings dataclasses of the
analysis commands (analysis/settings.py).  ``test_no_default_is_written_twice`` scans the source of every
module of the tree (the packages and tests/benchmarks; the tests themselves hold oracles
and are not scanned) with ``ast`` and fails, per file, on each site that writes one of
those values again:

- a parameter default, keyword argument or assignment binding a field's name (or its
  alias: ``rate`` for ``rate_hz``, ``omega_d_mode`` for ``omega_d``, ``controller``; a
  module constant's lower-case name: ``RATE_HZ``, ``DURATION_S``) to that field's default
  value, e.g. ``rate_hz=1000.0``, ``exact_floor: float = 1e-4``,
  ``add_argument("--rate", default=1000.0)``, ``seed=0``;
- a CLI help string that retypes the default of its flag's field ("(default 4.2 4.5 4.5)");
- a tuple/list literal equal to a whole choice list, e.g. ``("ft", "pd")``;
- a (non-docstring) string listing three or more of a choice list's quoted names;
- the alpha_2 rule ``2 * a / (1 + a)`` of Theorem 1 (its home: Gains.theorem1_alpha_2).
"""
import ast
import dataclasses
import re
from pathlib import Path

import numpy as np
import pytest

from quadsym import ControllerConfig, Gains, Params, Scenario, Vehicle, defaults, simulate
from quadsym_analysis.settings import LinearizeSettings, LyapunovSettings
from quadsym.integrators import INTEGRATORS
from quadsym.params import CONTROLLERS, DEFAULT_CONTROLLER, DISTURBANCE_MODES, OMEGA_D_MODES

ROOT = Path(__file__).resolve().parents[1]
#: Not scanned: the homes of the defaults (the loop's parameters; the commands' and studies'
#: defaults and limits; the analysis commands' settings).
HOMES = {"quadsym/params.py", "quadsym/defaults.py", "analysis/settings.py"}

SCANNED = sorted(str(p.relative_to(ROOT)) for d in ("quadsym", "analysis", "codegen", "tests/benchmarks")
                 for p in (ROOT / d).rglob("*.py"))
CHOICE_LISTS = {"CONTROLLERS": CONTROLLERS, "OMEGA_D_MODES": OMEGA_D_MODES,
                "DISTURBANCE_MODES": DISTURBANCE_MODES, "INTEGRATORS": INTEGRATORS}
#: Where a choice list is defined outside params.py (that one definition is not a retyping).
CHOICE_HOMES = {"INTEGRATORS": "quadsym/structure.py"}
ALIASES = {"rate_hz": ("rate",), "omega_d": ("omega_d_mode",)}


#: Command and study defaults of quadsym.defaults, by the names a signature, a field or a
#: flag binds them to.
STUDY_DEFAULTS = {"seed": ("SEED",), "duration": ("STUDY_DURATION_S", "LINEARIZE_DURATION_S"),
                  "lemma2_duration": ("LEMMA2_DURATION_S",), "band": ("RELATIVE_BAND",),
                  "worker_timeout": ("WORKER_TIMEOUT_S",)}


def _defaults():
    """{binding name: [(home, default), ...]} for every field default of every parameter and
    settings dataclass, and every default of quadsym.defaults."""
    out = {"controller": [("params.DEFAULT_CONTROLLER", DEFAULT_CONTROLLER)]}
    for name, constants in STUDY_DEFAULTS.items():
        for c in constants:
            out.setdefault(name, []).append((f"quadsym.defaults.{c}", getattr(defaults, c)))
    for cls in (Vehicle, Gains, ControllerConfig, Scenario, LyapunovSettings, LinearizeSettings):
        for f in dataclasses.fields(cls):
            if f.default is None or isinstance(f.default, (bool, tuple)) and cls not in (Vehicle, Gains):
                continue
            for name in (f.name, *ALIASES.get(f.name, ())):
                out.setdefault(name, []).append((f"{cls.__name__}.{f.name}", f.default))
    return out


DEFAULTS = _defaults()
NOT_CONSTANT = object()


def _const(node):
    """The value of a constant expression (numbers, strings, tuples, + - * /), else NOT_CONSTANT."""
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        v = _const(node.operand)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            return -v if isinstance(node.op, ast.USub) else v
    if isinstance(node, ast.BinOp) and isinstance(node.op, (ast.Div, ast.Mult, ast.Add, ast.Sub)):
        a, b = _const(node.left), _const(node.right)
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (a, b)):
            try:
                return {ast.Div: a / b if b else NOT_CONSTANT, ast.Mult: a * b, ast.Add: a + b,
                        ast.Sub: a - b}[type(node.op)]
            except OverflowError:
                return NOT_CONSTANT
    if isinstance(node, (ast.Tuple, ast.List)):
        vals = tuple(_const(e) for e in node.elts)
        return NOT_CONSTANT if any(v is NOT_CONSTANT for v in vals) else vals
    return NOT_CONSTANT


def _same(value, default):
    if isinstance(default, tuple):
        return (isinstance(value, tuple) and len(value) == len(default)
                and all(_same(v, d) for v, d in zip(value, default)))
    if isinstance(default, str) or isinstance(value, str):
        return value == default
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and float(value) == float(default))


def _render(default):
    """How a help text may spell a default: '1000', '0.0001', '1e-4', '4.2 4.5 4.5', '-2/7'."""
    if isinstance(default, tuple):
        return {" ".join(f"{x:g}" for x in default), ", ".join(f"{x:g}" for x in default)}
    if isinstance(default, str):
        return {default}
    out = {f"{default:g}", repr(float(default)), f"{default:.0e}".replace("e-0", "e-")}
    for den in range(2, 10):
        num = default * den
        if num == round(num) and abs(num) < 100:
            out.add(f"{int(round(num))}/{den}")
            break
    return out


def _flag_name(call):
    """``"rate"`` for ``add_argument("--rate", ...)``, else None."""
    if (isinstance(call.func, ast.Attribute) and call.func.attr == "add_argument" and call.args
            and isinstance(call.args[0], ast.Constant) and isinstance(call.args[0].value, str)):
        return call.args[0].value.lstrip("-").replace("-", "_")
    return None


def _is_alpha2_rule(node):
    """``2 * a / (1 + a)`` (any operand order)."""
    if not (isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div)):
        return False
    num, den = node.left, node.right
    if not (isinstance(num, ast.BinOp) and isinstance(num.op, ast.Mult)
            and isinstance(den, ast.BinOp) and isinstance(den.op, ast.Add)):
        return False
    two = [x for x in (num.left, num.right) if _const(x) == 2]
    one = [x for x in (den.left, den.right) if _const(x) == 1]
    rest = [ast.dump(x) for x in (num.left, num.right, den.left, den.right) if _const(x) not in (1, 2)]
    return bool(two and one and len(rest) == 2 and rest[0] == rest[1])


def _docstrings(tree):
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def default_sites(path, root=ROOT):
    """``["line: what"]`` for every site of ``path`` that writes a default or choice list again."""
    tree = ast.parse((root / path).read_text(), filename=path)
    docs, sites = _docstrings(tree), []

    def bound(name, value_node, line, how):
        # a module constant binds its lower-case name (RATE_HZ = 1000.0 is rate_hz; DURATION_S
        # is duration)
        key = name.lower().removesuffix("_s") if name.isupper() else name
        for home, default in DEFAULTS.get(key, ()):
            value = _const(value_node)
            if value is not NOT_CONSTANT and _same(value, default):
                sites.append(f"{line}: {how} {name}={ast.unparse(value_node)} (home: {home})")
                return

    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = node.args
            pos = a.posonlyargs + a.args
            for arg, d in zip(pos[len(pos) - len(a.defaults):], a.defaults):
                bound(arg.arg, d, d.lineno, "parameter default")
            for arg, d in zip(a.kwonlyargs, a.kw_defaults):
                if d is not None:
                    bound(arg.arg, d, d.lineno, "parameter default")
        elif isinstance(node, ast.Call):
            flag = _flag_name(node)
            for kw in node.keywords:
                if kw.arg == "default" and flag:
                    bound(flag, kw.value, kw.value.lineno, f"CLI default of --{flag}:")
                elif kw.arg == "help" and flag in DEFAULTS and isinstance(kw.value, ast.Constant):
                    text = str(kw.value.value)
                    for home, default in DEFAULTS[flag]:
                        if re.search(r"default", text) and any(
                                re.search(rf"default[^)]*(?<![\w.]){re.escape(r)}(?![\w.])", text)
                                for r in _render(default)):
                            sites.append(f"{kw.value.lineno}: help of --{flag} retypes its default "
                                         f"{default!r} (home: {home})")
                            break
                elif kw.arg:
                    bound(kw.arg, kw.value, kw.value.lineno, "keyword argument")
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value:
            bound(node.target.id, node.value, node.lineno, "assignment")
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                if isinstance(t, ast.Name):
                    bound(t.id, node.value, node.lineno, "assignment")
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            vals = [_const(e) for e in node.elts]
            for name, choices in CHOICE_LISTS.items():
                if CHOICE_HOMES.get(name) == path and tuple(vals) == choices:
                    continue
                if len(vals) >= 2 and all(isinstance(v, str) for v in vals) and set(vals) == set(choices):
                    sites.append(f"{node.lineno}: the choice list {tuple(vals)!r} (home: {name})")
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in docs):
            for name, choices in CHOICE_LISTS.items():
                quoted = [c for c in choices if re.search(rf"""['"]{c}['"]""", node.value)]
                if len(quoted) >= 3:
                    sites.append(f"{node.lineno}: a string listing {quoted} (home: {name})")
        if _is_alpha2_rule(node):
            sites.append(f"{node.lineno}: the alpha_2 rule {ast.unparse(node)} "
                         "(home: Gains.theorem1_alpha_2)")
    return sorted(set(sites), key=lambda s: int(s.split(":")[0]))


@pytest.mark.parametrize("path", [p for p in SCANNED if p not in HOMES])
def test_no_default_is_written_twice(path):
    sites = default_sites(path)
    assert not sites, f"{path} writes defaults or choice lists that have a home:\n  " + "\n  ".join(sites)


def test_the_scan_finds_what_it_looks_for(tmp_path):
    """The scanner against a file with one of each kind of site (and look-alikes that are not)."""
    src = '''
def f(x, rate_hz=1000.0, exact_floor=1e-4, tol=1e-4, controller="ft", omega_d_mode="filter"):
    """Docstring naming 'filter', 'backward', 'exact' is fine."""
    p.add_argument("--rate", default=1000.0, help="rate, Hz")
    p.add_argument("--K-p", default=None, help="gains (default 4.2 4.5 4.5)")
    p.add_argument("--r", default=None, help="r (default -2/7)")
    p.add_argument("--samples", default=1000.0, help="count (default 1000)")
    for c in ("ft", "pd"):
        pass
    choices = ("rk4", "cvodes")
    msg = "must be one of ('filter', 'backward', 'exact', 'zero')"
    a2 = 2 * a1 / (1 + a1)
    ok = 2 * a1 / (1 + b1)
    g(rate_hz=500.0, K_d=(3.8, 3.8, 3.8), r=-2 / 7)
    duration: float = 40.0
    RATE_HZ = 1000.0
def h(seed=0, band=0.02, lemma2_duration=10.0, starts=3): pass
'''
    (tmp_path / "probe.py").write_text(src)
    sites = default_sites("probe.py", root=tmp_path)
    text = "\n".join(sites)
    for needle in ["2: parameter default rate_hz=1000.0", "2: parameter default exact_floor=0.0001",
                   "2: parameter default controller='ft'", "2: parameter default omega_d_mode='filter'",
                   "4: CLI default of --rate: rate=1000.0", "5: help of --K_p retypes",
                   "6: help of --r retypes", "8: the choice list ('ft', 'pd')",
                   "10: the choice list ('rk4', 'cvodes')", "11: a string listing",
                   "12: the alpha_2 rule", "14: keyword argument K_d=(3.8, 3.8, 3.8)",
                   "14: keyword argument r=-2 / 7", "15: assignment duration=40.0",
                   "16: assignment RATE_HZ=1000.0 (home: ControllerConfig.rate_hz)",
                   "17: parameter default seed=0 (home: quadsym.defaults.SEED)",
                   "17: parameter default band=0.02 (home: quadsym.defaults.RELATIVE_BAND)",
                   "17: parameter default lemma2_duration=10.0 (home: quadsym.defaults.LEMMA2_DURATION_S)"]:
        assert needle in text, (needle, sites)
    assert "tol" not in text and "samples" not in text and "13:" not in text and "3:" not in text
    assert "rate_hz=500.0" not in text
    assert len(sites) == 18, sites


# ---- simulate() takes its defaults from the params it is given (issue 10's bug) ----------

def _run(**kw):
    return simulate(compiled=False, **kw)


def test_params_rate_is_flown_and_a_keyword_overrides_it():
    p = Params(config=ControllerConfig(rate_hz=500.0), scenario=Scenario(duration=0.2))
    tr = _run(params=p)
    assert tr.t.size == 100 and tr.t[1] == pytest.approx(1 / 500, rel=1e-15)
    assert tr.meta["rate_hz"] == 500.0 and tr.meta["duration"] == 0.2
    tr = _run(params=p, rate_hz=250.0)
    assert tr.t.size == 50 and tr.t[1] == pytest.approx(1 / 250, rel=1e-15)
    tr = _run(params=p, duration=0.1)
    assert tr.t.size == 50


def test_params_disturbance_is_flown_and_a_keyword_overrides_it():
    short = dict(duration=0.5)
    p = Params(scenario=Scenario(disturbance="accel", **short))
    calm = _run(params=Params(scenario=Scenario(**short)))
    disturbed = _run(params=p)
    assert disturbed.meta["disturbance"] == "accel"
    # the disturbance is an angular acceleration A sin(w t) added to dOmega/dt: with the
    # same commands the body rate would differ by A (1 - cos w t)/w; the closed loop reacts,
    # but over the first period the gyroscopic coupling changes that by < 1e-3 of it
    A, w = np.array(Scenario().disturbance_amplitude), np.array(Scenario().disturbance_frequency)
    h = disturbed.t[1]
    d_omega = disturbed.omega[1] - calm.omega[1]
    assert d_omega == pytest.approx(A * (1 - np.cos(w * h)) / w, rel=1e-3)
    assert np.max(np.abs(disturbed.p - calm.p)) > 1e-4
    overridden = _run(params=p, disturbance="none")
    assert overridden.meta["disturbance"] == "none"
    assert np.array_equal(overridden.p, calm.p)
    explicit = _run(params=Params(scenario=Scenario(**short)), disturbance="accel")
    assert np.array_equal(explicit.p, disturbed.p)


@pytest.mark.parametrize("kw,match", [
    (dict(rate_hz=True), r"^rate_hz = True must be a finite number > 0 \(not bool\)$"),
    (dict(duration="2"), r"^duration = '2' must be a finite number > 0 \(not str\)$"),
    (dict(duration=10 ** 400), r"^duration = 1000.* must be a finite number > 0$"),
    (dict(duration=1e300), r"duration \* rate_hz = 1e\+303 samples must be <= 5,000,000"),
    (dict(controller=["ft"]), r"controller = \['ft'\] must be one of \('ft', 'pd'\)"),
    (dict(disturbance=1), r"disturbance = 1 must be one of \('none', 'torque', 'accel'\)"),
    (dict(omega_d=None, integrator="euler"), r"integrator = 'euler' must be one of"),
    (dict(substeps=True), r"substeps = True must be an integer >= 1"),
    (dict(rate_hz=20.0), r"ControllerConfig.filter_wn = 15.0 rad/s must be <= 0.2 rate_hz"),
])
def test_simulate_rejects_bad_keywords_by_name(kw, match):
    from quadsym import ParameterError
    with pytest.raises(ParameterError, match=match):
        _run(**kw)
