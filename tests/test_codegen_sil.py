"""Software in the loop: the C controller flies the CasADi plant like the Python loop does."""
import numpy as np
import pytest

from quadsym.cli import main as quadsym_main

from quadsym_codegen.sil import POSITION_TOLERANCE, sil


@pytest.mark.parametrize("precision", ["double", "float"])
def test_sil_matches_the_python_closed_loop_on_the_paper_scenario(precision):
    res = sil(precision=precision, duration=40.0)
    assert res.t.size == 40000 and np.all(res.rc == 0)
    assert res.position_error <= POSITION_TOLERANCE[precision]
    # the C-controlled vehicle reaches the second reference of (53) like the Python one
    assert np.max(np.abs(res.x[-1, :3] - np.array([3.0, 1.0, 1.0]))) < 1e-3
    if precision == "double":
        assert res.position_error < 1e-9 and res.attitude_error < 1e-6


@pytest.mark.parametrize("controller,disturbance", [("pd", "accel"), ("ft", "torque")])
def test_sil_with_disturbance(controller, disturbance):
    res = sil(controller=controller, disturbance=disturbance, duration=10.0)
    assert np.all(res.rc == 0) and res.position_error <= POSITION_TOLERANCE["double"]


def test_sil_backward_mode_difference_is_the_plant_evaluation_order():
    """With backward differences the closed loop amplifies rounding (1/h, 1/h^2 and the
    non-Lipschitz sig^a): simulate() and the SIL loop differ in the plant's last bits
    (simulate fuses plant and controller with CSE) and diverge after ~1 s.  Flying the
    Python controller in the SIL's own plant loop shows the C controller is not the
    cause: that trajectory is bit-identical to the C-flown one."""
    res = sil(omega_d="backward", duration=2.0, same_loop=True)
    d = np.max(np.abs(res.x[:, :3] - res.reference.p), axis=1)
    assert np.all(res.rc == 0) and d[res.t < 0.5].max() < 1e-9
    # the same Python controller in the same plant loop: identical to the C-flown one
    assert res.same_loop_error == 0.0


def test_sil_command_line(tmp_path, capsys):
    out = tmp_path / "sil.csv"
    rc = quadsym_main(["sil", "--duration", "5", "--precision", "float", "--out", str(out)])
    text = capsys.readouterr().out
    assert rc == 0 and "PASS" in text and "max |p_C - p_python|" in text
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (5000, 12)
    assert np.max(np.abs(data[:, 1:4] - data[:, 4:7])) <= POSITION_TOLERANCE["float"]


def test_sil_command_line_fails_beyond_the_tolerance(capsys):
    rc = quadsym_main(["sil", "--duration", "1", "--precision", "float", "--tolerance", "1e-300"])
    assert rc == 1 and "FAIL" in capsys.readouterr().out
