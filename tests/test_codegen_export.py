"""The export itself: provenance of generated/, command line, documentation, defaults."""
import inspect
import json
import re
from pathlib import Path

import numpy as np
import pytest

import quadsym
from quadsym.cli import main as quadsym_main
from quadsym.theta import CONTROLLER_THETA_NAMES

from quadsym_codegen import postprocess
from quadsym_codegen.export import PARAM_DOC, ExportError, export_c, load_export

GENERATED = Path(__file__).resolve().parents[1] / "generated"
REGENERATE = "quadsym export-c --out-dir generated"


def test_generated_has_not_drifted(tmp_path):
    """Regenerate the default export; every C file and the manifest must be identical."""
    committed = json.loads((GENERATED / "manifest.json").read_text())
    exp = export_c(tmp_path, controller="ft", precision="double", omega_d="filter")
    fresh = exp.manifest
    changed = sorted(k for k in fresh["inputs"] if fresh["inputs"][k] != committed["inputs"].get(k))
    assert fresh["inputs_sha256"] == committed["inputs_sha256"], (
        f"generated/ is stale (changed inputs: {changed}); run `{REGENERATE}` and commit")
    for name, sha in fresh["files"].items():
        assert (GENERATED / name).read_text() == (tmp_path / name).read_text(), (
            f"generated/{name} differs from a fresh export; run `{REGENERATE}`")
        assert committed["files"][name] == sha
    assert fresh == committed

    def rows(path):
        return [line.split() for line in path.read_text().splitlines()]
    old, new = rows(GENERATED / "test_vectors.txt"), rows(tmp_path / "test_vectors.txt")
    assert len(old) == len(new)
    for a, b in zip(old, new):
        assert len(a) == len(b) and a[0] == b[0]
        if a[0] == "step":
            assert a[:2] == b[:2]
            va = np.array([float.fromhex(t) for t in a[2:]])
            vb = np.array([float.fromhex(t) for t in b[2:]])
            assert np.allclose(va, vb, rtol=1e-12, atol=0, equal_nan=True)


def test_manifest_hash_covers_the_model_parameters_and_options(tmp_path):
    base = export_c(tmp_path / "a", vectors=False).manifest["inputs_sha256"]
    other = {
        "pd": export_c(tmp_path / "b", controller="pd", vectors=False),
        "float": export_c(tmp_path / "c", precision="float", vectors=False),
        "mode": export_c(tmp_path / "d", omega_d="backward", vectors=False),
        "params": export_c(tmp_path / "e", vectors=False, params=quadsym.Params(
            gains=quadsym.Gains(K_p=(4.0, 4.5, 4.5)))),
    }
    hashes = {k: e.manifest["inputs_sha256"] for k, e in other.items()}
    assert len(set(hashes.values()) | {base}) == 5
    assert other["params"].manifest["inputs"]["theta"]["K_px"] == 4.0
    m = other["pd"].manifest["inputs"]
    assert m["exponents"] == [1.0, 1.0, 1.0, 1.0] and m["casadi_version"] == __import__("casadi").__version__
    # same inputs -> byte-identical output
    again = export_c(tmp_path / "f", vectors=False)
    assert again.manifest == export_c(tmp_path / "a", vectors=False).manifest


def test_defaults_in_the_c_source_are_the_python_parameters():
    """Parse the designated initializer of generated/quadsym_ctrl.c (oracle: params.py)."""
    src = (GENERATED / "quadsym_ctrl.c").read_text()
    vals = dict(re.findall(r"^\s+\.(\w+)\s*=\s*([-+0-9.eE]+),", src, re.M))
    assert list(vals) == list(CONTROLLER_THETA_NAMES)
    theta = quadsym.Controller().theta
    assert np.array_equal([float(vals[n]) for n in CONTROLLER_THETA_NAMES], theta)
    assert float(vals["m"]) == 0.468 and float(vals["K_px"]) == 4.2 and float(vals["beta_2"]) == 5.0


def test_header_documents_every_parameter_and_return_code():
    hdr = (GENERATED / "quadsym_ctrl.h").read_text()
    assert set(PARAM_DOC) == set(CONTROLLER_THETA_NAMES)
    for n in CONTROLLER_THETA_NAMES:
        assert re.search(rf"quadsym_real {n};\s+/\* [^*:]+: \w", hdr), n
    codes = dict(re.findall(r"#define QUADSYM_CTRL_(OK|ERR_\w+) (\d+)\s+/\*", hdr))
    assert sorted(map(int, codes.values())) == list(range(8))
    assert "typedef struct quadsym_ctrl quadsym_ctrl_t;" in hdr
    for proto in ("void quadsym_ctrl_init(quadsym_ctrl_t *c);",
                  "void quadsym_ctrl_reset(quadsym_ctrl_t *c);",
                  "int quadsym_ctrl_step(quadsym_ctrl_t *c, const quadsym_real state[13],"):
        assert proto in hdr


def test_float_export_source_has_no_double_math_or_literals(tmp_path):
    exp = export_c(tmp_path, precision="float", vectors=False)
    src = exp.path("_ctrl_casadi.c").read_text()
    assert postprocess.double_math_calls(src) == []
    code = "".join(t for is_code, t in postprocess._split_outside_comments(src) if is_code)
    assert not re.findall(r"(?<![\w.])\d+\.\d*(?:[eE][+-]?\d+)?(?![\w.f])", code)
    assert "sqrtf(" in src and re.search(r"\b(?:powf|expf)\(", src)


def test_load_export_round_trips(tmp_path):
    exp = export_c(tmp_path, controller="pd", omega_d="zero", prefix="pdz", vectors=False)
    back = load_export(tmp_path)
    assert back.options == exp.options and np.array_equal(back.theta, exp.theta)


# ---- command line --------------------------------------------------------------------

def test_cli_export_c_writes_the_export(tmp_path, capsys):
    rc = quadsym_main(["export-c", "--out-dir", str(tmp_path), "--controller", "pd",
                       "--precision", "float", "--omega-d", "backward", "--prefix", "fc"])
    assert rc == 0
    names = {p.name for p in tmp_path.iterdir()}
    assert names == {"fc_ctrl.c", "fc_ctrl.h", "fc_ctrl_casadi.c", "fc_ctrl_casadi.h",
                     "manifest.json", "test_vectors.txt", "outputs.json"}   # + the output set's
    man = json.loads((tmp_path / "manifest.json").read_text())
    assert man["inputs"]["options"] == {"controller": "pd", "precision": "float",
                                        "omega_d": "backward", "prefix": "fc",
                                        "attitude_law": "paper", "motor_order": "quadsym"}
    out = capsys.readouterr().out      # the count and the names are the files there
    assert out.startswith(f"wrote {len(names)} files to {tmp_path}: {', '.join(sorted(names))}\n")
    sets = json.loads((tmp_path / "outputs.json").read_text())
    assert sets["arguments"]["attitude_law"] == "paper"      # resolved, not null


@pytest.mark.parametrize("argv", [
    ["export-c"],                                              # --out-dir missing
    ["export-c", "--out-dir", "x", "--precision", "half"],
    ["export-c", "--out-dir", "x", "--controller", "lqr"],
    ["export-c", "--out-dir", "x", "--omega-d", "magic"],
    ["export-c", "--out-dir", "x", "--prefix", "9lives"],
    ["export-c", "--out-dir", "x", "--prefix", "has-dash"],
    ["export-c", "--out-dir", "x", "--bogus"],
    ["sil", "--precision", "half"],
    ["sil", "--duration", "-1"],
    ["sil", "--rate", "nan"],
])
def test_cli_bad_flags_exit_2_with_one_line(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        quadsym_main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) >= 1 and "error:" in err[-1]


@pytest.mark.parametrize("kwargs,word", [({"precision": "half"}, "precision"),
                                         ({"controller": "lqr"}, "controller"),
                                         ({"omega_d": "magic"}, "omega_d"),
                                         ({"prefix": "a b"}, "prefix")])
def test_python_api_rejects_bad_options_naming_them(tmp_path, kwargs, word):
    with pytest.raises(ExportError, match=word):
        export_c(tmp_path, vectors=False, **kwargs)


def test_every_public_argument_is_documented():
    from quadsym_codegen import sil as sil_mod
    for fn in (export_c, sil_mod.sil):
        doc = inspect.getdoc(fn)
        for name in inspect.signature(fn).parameters:
            assert re.search(rf"^{name} :", doc, re.M), f"{fn.__name__}: {name} undocumented"
