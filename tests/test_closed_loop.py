"""The CasADi closed loop against the independent numpy one, and what section 4 claims."""
import csv

import numpy as np
import pytest

from numpy_reference import Reference
from quadsym import Params, Scenario
from quadsym.metrics import convergence_times, settling_time
from quadsym.params import ParameterError
from quadsym.simulation import CSV_COLUMNS, simulate


@pytest.fixture(scope="module")
def runs():
    return {c: simulate(controller=c) for c in ("ft", "pd")}


@pytest.mark.slow
def test_casadi_closed_loop_matches_plain_numpy_over_the_whole_scenario(runs):
    sc = Scenario()
    xs, ws = Reference(omega_d="filter", wn=15.0).simulate(
        sc.initial_state(), lambda t: sc.reference_at(t)[0], 40000)
    tr = runs["ft"]
    assert np.abs(xs[:, 0:3] - tr.p).max() < 1e-8
    assert np.abs(xs[:, 3:6] - tr.v).max() < 1e-7
    assert np.abs(xs[:, 6:10] - tr.q).max() < 1e-7
    # The rates agree less well (1.4e-5 rad/s, at t = 1.6 s in the saturated transient):
    # the oracle computes q_d through (26)'s asin/atan and (27)'s trig, the controller by
    # half-angle identities (equal to 3e-16, test_model.py), and sig^(3/7) and the
    # saturations amplify that last-bit difference along the trajectory.
    assert np.abs(xs[:, 10:13] - tr.omega).max() < 5e-5


def test_pd_zero_feedforward_matches_numpy():
    sc = Scenario()
    xs, ws = Reference(omega_d="zero", alpha_1=1.0, alpha_2=1.0, r=0.0).simulate(
        sc.initial_state(), lambda t: sc.reference_at(t)[0], 5000)
    tr = simulate(controller="pd", omega_d="zero", duration=5.0)
    assert np.abs(xs[:, 0:3] - tr.p).max() < 1e-9
    assert np.abs(ws - tr.w).max() < 1e-6


def test_compiled_equals_casadi_virtual_machine():
    a = simulate(duration=3.0, disturbance="accel")
    b = simulate(duration=3.0, disturbance="accel", compiled=False)
    assert np.abs(a.p - b.p).max() < 1e-12 and np.abs(a.aux - b.aux).max() < 1e-9


def test_cvodes_agrees_with_rk4():
    a = simulate(duration=2.0, integrator="rk4")
    b = simulate(duration=2.0, integrator="cvodes")
    assert np.abs(a.p - b.p).max() < 1e-6
    assert np.abs(a.q - b.q).max() < 1e-6


def test_both_controllers_reach_both_targets(runs):
    for tr in runs.values():
        for t_end, target in ((20.0, [2, 2, -3]), (40.0, [3, 1, 1])):
            k = int(round(t_end * 1000)) - 1
            assert np.abs(tr.p[k] - target).max() < 1e-3
        assert np.all(np.abs(tr.euler[-1]) < 1e-3)


def test_ft_converges_faster_than_pd_on_every_axis(runs):
    ft = convergence_times(runs["ft"])
    pd = convergence_times(runs["pd"])
    for seg_ft, seg_pd in zip(ft, pd):
        assert np.all(np.array(seg_ft["times"]) < np.array(seg_pd["times"])), (seg_ft, seg_pd)


def test_ft_rejects_the_acceleration_disturbance_better_than_pd():
    late = slice(10000, 20000)
    res = {}
    for c in ("ft", "pd"):
        tr = simulate(controller=c, disturbance="accel", duration=20.0)
        res[c] = np.abs(tr.p[late] - tr.ref[late]).max(axis=0)
    assert np.all(res["ft"] < 0.1 * res["pd"])


def test_disturbance_as_printed_exceeds_authority_and_the_vehicle_is_lost():
    tr = simulate(controller="ft", disturbance="torque", duration=20.0)
    assert np.abs(tr.p[-1] - tr.ref[-1]).max() > 10.0
    assert np.count_nonzero(tr.n_clipped) > 1000


def test_trajectory_shapes_and_csv(tmp_path, runs):
    tr = runs["ft"]
    n = 40000
    assert tr.t.shape == (n,) and tr.p.shape == (n, 3) and tr.v.shape == (n, 3)
    assert tr.q.shape == (n, 4) and tr.omega.shape == (n, 3) and tr.w.shape == (n, 4)
    assert tr.t[1] == pytest.approx(1e-3)
    assert np.abs(np.linalg.norm(tr.q, axis=1) - 1).max() < 1e-14      # renormalised each period
    path = tmp_path / "run.csv"
    tr.to_csv(path)
    with open(path) as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == CSV_COLUMNS
    assert len(rows) == n + 1
    first = np.array(rows[1], float)
    assert first[1:4].tolist() == [0, 0, 0] and first[-3:].tolist() == [2, 2, -3]
    assert first[7:11] == pytest.approx(Scenario().q0, abs=1e-9)


def test_settling_time_by_hand():
    t = np.arange(11.0)
    y = np.array([0, 5, 9, 11, 10.5, 9.9, 10.1, 10, 10, 10, 10])
    assert settling_time(t, y, 10.0, 0.02) == 5.0          # |y - 10| <= 0.02 * 10 from t = 5 on
    assert settling_time(t, y, 10.0, 0.6, absolute=True) == 4.0
    assert settling_time(t, y[::-1] * 0 + 3, 10.0, 0.02) == float("inf")


@pytest.mark.parametrize("kw,match", [
    (dict(controller="lqr"), "controller = 'lqr' must be one of"),
    (dict(disturbance="wind"), "disturbance = 'wind' must be one of"),
    (dict(integrator="euler"), "integrator = 'euler' must be one of"),
    (dict(omega_d="psychic"), "omega_d = 'psychic' must be one of"),
    (dict(duration=-1.0), "duration = -1.0 must be a finite number > 0"),
    (dict(rate_hz=float("nan")), "rate_hz = nan must be a finite number > 0"),
    (dict(params="paper"), "params = 'paper' must be a quadsym.Params"),
    (dict(effectiveness=(1, 1, 1, 2)), "effectiveness = .* must be 4 values in"),
])
def test_simulate_rejects_bad_arguments(kw, match):
    with pytest.raises(ParameterError, match=match):
        simulate(duration=kw.pop("duration", 0.01), **kw)


def test_a_blown_up_integration_raises_instead_of_returning_garbage():
    from quadsym.simulation import SimulationError
    p = Params(scenario=Scenario(disturbance_amplitude=(1e6, 1e6, 1e6),
                                 disturbance_frequency=(1e3, 1e3, 1e3)))
    with pytest.raises(SimulationError, match=r"non-finite state or command at t = 0.005 s"):
        simulate(disturbance="torque", params=p, duration=0.5)


def test_parameter_buffer_is_refilled_when_parameters_change():
    from quadsym import Gains
    other = Params(gains=Gains(K_p=(3.0, 3.0, 3.0)))
    a1 = simulate(duration=2.0)
    b = simulate(duration=2.0, params=other)
    a2 = simulate(duration=2.0)
    b_vm = simulate(duration=2.0, params=other, compiled=False)
    assert np.array_equal(a1.p, a2.p)
    assert np.abs(b.p - b_vm.p).max() < 1e-12
    assert np.abs(a1.p - b.p).max() > 1e-3


def test_zero_size_step_has_no_relative_settling_time_and_huge_runs_are_refused():
    t = np.arange(5.0)
    assert np.isnan(settling_time(t, [0, 0.4, 0.1, 0, 0], 0.0, 0.02))
    assert settling_time(t, [0, 0.4, 0.1, 0, 0], 0.0, 0.05, absolute=True) == 3.0
    with pytest.raises(ParameterError, match=r"5,000,000"):
        simulate(duration=1e4, rate_hz=1e6)
    with pytest.raises(ParameterError, match=r"rate_hz = 1000000000.0 Hz must be in \[1, 1e\+06\]"):
        simulate(duration=2.0, rate_hz=1e9)


def test_desired_euler_are_the_angles_of_26():
    """Trajectory.desired_euler (from q_d in aux) = (26)'s phi_d, theta_d of the logged mu."""
    import casadi as ca
    from quadsym.desired_attitude import desired_thrust_attitude
    tr = simulate(duration=2.0)
    mu = tr.aux[:, 0:3]
    mus = ca.SX.sym("mu", 3)
    f = ca.Function("f", [mus], list(desired_thrust_attitude(mus, 0.468, 9.81, 0.0))).map(mu.shape[0])
    T_d, phi_d, theta_d = (np.array(v).ravel() for v in f(mu.T))
    eul = tr.desired_euler
    assert np.abs(eul[:, 0] - phi_d).max() < 1e-12 and np.abs(eul[:, 1] - theta_d).max() < 1e-12
    assert np.abs(eul[:, 2]).max() < 1e-12                 # psi_d = 0
    assert np.abs(tr.T_cmd - T_d).max() < 1e-12


def test_fly_many_keeps_the_order_and_the_plain_loop_results():
    from quadsym.simulation import fly_many
    durations = [0.5, 0.2, 0.3, 0.1]
    got = list(fly_many(lambda d: simulate(duration=d), durations))
    assert [tr.t.size for tr in got] == [500, 200, 300, 100]
    for d, tr in zip(durations, got):
        ref = simulate(duration=d)
        np.testing.assert_array_equal(tr.p, ref.p)
        np.testing.assert_array_equal(tr.aux, ref.aux)

    def fly(d):
        if d == 0.2:
            raise ValueError("flight 0.2 failed")
        return simulate(duration=d)
    with pytest.raises(ValueError, match="flight 0.2 failed"):
        list(fly_many(fly, durations))
    for bad in (0, True, 1.5):
        with pytest.raises(ParameterError, match=f"threads = {bad!r} must be an integer >= 1"):
            list(fly_many(fly, durations, threads=bad))
