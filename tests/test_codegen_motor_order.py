"""The export's motor order: which rotor_speed output is which rotor, for PX4 and Crazyflie.

Oracle: the flight stacks' own numbering, written here by position and spin (PX4 quad-X:
1 front right CCW, 2 back left CCW, 3 front left CW, 4 back right CW; Crazyflie: M1 front
right CCW, M2 back right CW, M3 back left CCW, M4 front left CW), matched to quadsym's
rotors through Vehicle.rotor_table().
"""
import subprocess
import sys

import numpy as np
import pytest

import quadsym
from quadsym import presets

STACKS = {
    "px4": [("front right", "CCW"), ("back left", "CCW"), ("front left", "CW"), ("back right", "CW")],
    "crazyflie": [("front right", "CCW"), ("back right", "CW"), ("back left", "CCW"), ("front left", "CW")],
}


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "quadsym.cli", *map(str, args)],
                          capture_output=True, text=True)


@pytest.mark.parametrize("order", sorted(STACKS))
def test_motor_map_puts_each_stack_motor_on_its_rotor(order):
    from quadsym_codegen.options import MOTOR_ORDERS
    rows = presets.load("x500").vehicle.rotor_table()
    got = [(rows[i]["position"], rows[i]["spin"]) for i in MOTOR_ORDERS[order]]
    assert got == STACKS[order]


@pytest.mark.slow
@pytest.mark.parametrize("order", sorted(STACKS))
def test_exported_outputs_come_in_the_stacks_order(tmp_path, order):
    """Through the CLI: the header names each output, and the compiled step writes the
    Python controller's rotor speeds permuted to the stack's order."""
    res = _cli("export-c", "--preset", "crazyflie2", "--motor-order", order, "--out-dir", tmp_path / "c")
    assert res.returncode == 0, res.stderr
    header = (tmp_path / "c" / "quadsym_ctrl.h").read_text()
    for j, (where, spin) in enumerate(STACKS[order]):
        line = next(l for l in header.splitlines() if f"rotor_speed[{j}] = quadsym rotor" in l)
        assert where in line and line.rstrip().endswith(spin), line
    from quadsym_codegen.build import CController
    from quadsym_codegen.export import load_export
    from quadsym_codegen.options import MOTOR_ORDERS
    exp = load_export(tmp_path / "c")
    assert exp.options.motor_order == order
    ctrl = CController(exp, build_dir=tmp_path / "b")
    ctrl.init()
    p = presets.load("crazyflie2")
    py = quadsym.Controller("ft", params=p)
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        x = np.r_[rng.normal(0, 0.5, 6), q / np.linalg.norm(q), rng.normal(0, 1, 3)]
        ref = rng.normal(0, 1, 3)
        rc, w = ctrl.step(x, ref)
        assert rc == 0
        w_py = py.step(x, ref)
        np.testing.assert_allclose(w, w_py[list(MOTOR_ORDERS[order])], rtol=1e-12, atol=1e-9)
        # the rotors are really permuted (not all equal) for this check to mean something
        assert np.ptp(w_py) > 1.0


def test_a_stack_order_of_the_x_frame_is_refused_for_a_plus_vehicle(tmp_path):
    res = _cli("export-c", "--motor-order", "px4", "--out-dir", tmp_path / "c")
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1] == (
        "quadsym export-c: error: motor_order = 'px4' is an order of the 'x' frame's rotors; "
        "the vehicle's frame is 'plus'")
    assert not (tmp_path / "c").exists()


def test_the_default_header_names_the_plus_rotors():
    from quadsym_codegen.export import rotor_doc
    text = rotor_doc(quadsym.Vehicle(), "quadsym")
    assert "rotor_speed[0] = quadsym rotor 1: front" in text
    assert "rotor_speed[1] = quadsym rotor 2: left" in text
    assert "rotor_speed[3] = quadsym rotor 4: right" in text
