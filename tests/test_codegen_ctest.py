"""The standalone C test program (codegen/ctest) on fixed vectors from Python, under valgrind."""
import subprocess
from pathlib import Path

import pytest

from quadsym_codegen.export import export_c

ROOT = Path(__file__).resolve().parents[1]
CTEST = ROOT / "codegen" / "ctest"

pytestmark = pytest.mark.needs("make")


def make(target, export, prefix, build):
    return subprocess.run(["make", "-s", "-C", str(CTEST), target, f"EXPORT={export}",
                           f"PREFIX={prefix}", f"BUILD={build}"], capture_output=True, text=True)


@pytest.fixture(scope="module", params=[("ft", "double", "filter", "quadsym"),
                                        ("ft", "float", "filter", "qsf"),
                                        ("pd", "double", "backward", "qspd")])
def export(request, tmp_path_factory):
    controller, precision, omega_d, prefix = request.param
    d = tmp_path_factory.mktemp(f"ctest_{prefix}")
    export_c(d, controller=controller, precision=precision, omega_d=omega_d, prefix=prefix)
    return d, prefix


def test_c_program_passes_on_python_vectors(export, tmp_path):
    d, prefix = export
    res = make("test", d, prefix, tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0 failures" in res.stdout and "rejected as bad input" in res.stdout


@pytest.mark.needs("valgrind")
def test_c_program_is_clean_under_valgrind(export, tmp_path):
    d, prefix = export
    res = make("valgrind", d, prefix, tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "0 failures" in res.stdout


def test_c_program_fails_on_a_wrong_vector(tmp_path):
    d = tmp_path / "e"
    export_c(d)
    lines = (d / "test_vectors.txt").read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.startswith("step 0 "))
    f = lines[k].split()
    f[-1] = float.hex(float.fromhex(f[-1]) + 1e-3)          # one rotor speed off by 1e-3 rad/s
    lines[k] = " ".join(f)
    (d / "test_vectors.txt").write_text("\n".join(lines) + "\n")
    res = make("test", d, "quadsym", tmp_path / "b")
    assert res.returncode != 0 and "rotor_speed[3]" in res.stderr


def test_committed_generated_passes(tmp_path):
    res = make("test", ROOT / "generated", "quadsym", tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr


def test_c_program_checks_the_safe_output_exactly(tmp_path):
    """A rejected step's expected rotor speeds (the last accepted omega_min, 30 rad/s
    here) are compared exactly: 1e-9 rad/s off fails."""
    d = tmp_path / "e"
    export_c(d)
    lines = (d / "test_vectors.txt").read_text().splitlines()
    k = next(i for i, line in enumerate(lines)
             if line.startswith("step 5 ") and float.fromhex(line.split()[-1]) == 30.0)
    f = lines[k].split()
    f[-2] = float.hex(30.0 + 1e-9)
    lines[k] = " ".join(f)
    (d / "test_vectors.txt").write_text("\n".join(lines) + "\n")
    res = make("test", d, "quadsym", tmp_path / "b")
    assert res.returncode != 0 and "safe rotor_speed[2]" in res.stderr, res.stdout + res.stderr
