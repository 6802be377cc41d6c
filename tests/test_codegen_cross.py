"""Cross-compilation for a Cortex-M4F (arm-none-eabi-gcc), sizes from arm-none-eabi-size."""
import pytest

from quadsym_codegen import cross
from quadsym_codegen.export import export_c

pytestmark = pytest.mark.needs("arm-none-eabi")


@pytest.fixture(scope="module")
def sizes(tmp_path_factory):
    out = {}
    for prec in ("double", "float"):
        d = tmp_path_factory.mktemp(f"m4_{prec}")
        out[prec] = cross.cortex_m4(export_c(d / "e", precision=prec, vectors=False), d / "b")
    return out


def test_float_image_uses_the_fpu_only(sizes):
    r = sizes["float"]
    assert r["soft_double"] == [], f"double arithmetic in the float image: {r['soft_double']}"
    assert r["double_libm"] == []
    assert "sqrtf" in r["undefined"] and {"powf", "expf"} & set(r["undefined"])
    assert not {"malloc", "calloc", "realloc", "free"} & set(r["undefined"])


def test_double_image_needs_software_double(sizes):
    # FPv4-SP has no double unit: a double export pays software floating point
    assert "__aeabi_dmul" in sizes["double"]["soft_double"]
    assert {"pow", "exp"} & set(sizes["double"]["undefined"])


def test_sizes_fit_a_small_microcontroller(sizes):
    for prec, r in sizes.items():
        assert 1000 < r["objects_flash"] < 32 * 1024, (prec, r["objects_flash"])
        assert r["objects_ram"] == 0                # no static RAM in the export itself
        assert r["image_flash"] < 64 * 1024 and r["image_ram"] < 8 * 1024
        assert 0 < r["step_stack"] < 4096
    assert sizes["float"]["objects_flash"] < sizes["double"]["objects_flash"]


@pytest.mark.needs("qemu-system-arm")
@pytest.mark.parametrize("prec", ["float", "double"])
def test_the_export_runs_on_an_emulated_cortex_m4f_and_matches_python(tmp_path, prec):
    """The M4F image executed in QEMU (mps2-an386): 1000 steps with memory carried, compared
    on the target with the Python reference (newlib's libm, FPv4-SP / soft double)."""
    e = export_c(tmp_path / "e", precision=prec, vectors=False)
    r = cross.run_on_emulator(e, tmp_path / "b", n=1000)
    assert r["steps"] == 1000 and r["rc_bad"] == 0, r
    assert r["passed"] and r["max_err"] <= cross.EMULATOR_TOLERANCE[prec], r
    if prec == "float":      # float arithmetic really ran: not the double numbers
        assert r["max_err"] > 1e-9, r
        # and the check can fail: the same run against a tolerance it does not meet
        r2 = cross.run_on_emulator(e, tmp_path / "b2", n=1000, tolerance=r["max_err"] / 10)
        assert not r2["passed"], r2


@pytest.mark.needs("qemu-system-arm")
def test_the_emulator_check_uses_the_exports_own_parameters(tmp_path):
    """An export with other defaults (params=) is compared with the reference of those."""
    from quadsym import Params
    from quadsym.params import Gains
    p = Params(gains=Gains(K_p=(2.0, 4.5, 4.5)))
    e = export_c(tmp_path / "e", precision="float", vectors=False, params=p)
    r = cross.run_on_emulator(e, tmp_path / "b", n=300)
    assert r["passed"] and r["rc_bad"] == 0, r
