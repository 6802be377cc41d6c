"""The campaign's sampling, one batch at a time in numpy, against a plain per-draw oracle.

:func:`oracle_draws` and :func:`oracle_vectors` draw and assemble one run at a time in
plain Python, with :class:`~quadsym.params.Vehicle`, :class:`~quadsym.params.Scenario`
and :func:`~quadsym.theta.plant_theta` per draw (the campaign's code before it was made
batched): the batched code must give the same bits, so runs.csv cannot move.
"""
import math
from dataclasses import replace

import numpy as np
import pytest

from quadsym.campaign import sampling, spec as specs, vectors
from quadsym.campaign.sampling import DRAW_NAMES, _NUNIFORM, _U_FLIP, _brent_root, draw_names
from quadsym.params import ParameterError, Scenario, Vehicle
from quadsym.quaternion_numpy import multiply, tilt_deg
from quadsym.theta import plant_theta, plant_thetas

CASES = [
    ("mass=0.1,inertia=0.2,b=0.05,kappa=0.05,attitude=60,position=1,velocity=0.5,target=1", {}),
    ("mass=0.1,inertia=0.1,attitude=30,position=0.5,motor_lag=0.005,loe=0.05,noise_pos=0.001,"
     "noise_rate=0.002,delay=0.3", dict(disturbance="torque")),
    ("mass=0.2,attitude=170,omega_max=0.1,omega_min=30,dist_amp=0.5,dist_freq=0.3",
     dict(flip="reset", disturbance="accel")),
]


def oracle_rotation(u3, max_angle):
    """The rotation draw with scipy's brentq (the code before :func:`_brent_root`)."""
    from scipy.optimize import brentq
    cdf = lambda a: (a - math.sin(a)) / math.pi
    target = u3[0] * cdf(max_angle)
    a = 0.0 if target <= 0 else brentq(lambda x: cdf(x) - target, 0.0, max_angle, xtol=1e-14)
    z, phi = 2 * u3[1] - 1, 2 * math.pi * u3[2]
    r = math.sqrt(max(0.0, 1 - z * z))
    return np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * np.array([r * math.cos(phi), r * math.sin(phi), z])])


def oracle_draws(spec, start=0, stop=None):
    stop = spec.n if stop is None else stop
    p = spec.params()
    v, sc = p.vehicle, p.scenario
    k = spec.knob
    J = v.J_matrix
    amp0 = np.array(sc.disturbance_amplitude) if spec.disturbance != "none" else np.zeros(3)
    freq0 = np.array(sc.disturbance_frequency)
    names = draw_names(spec)
    out = np.empty((stop - start, len(names)))
    for i in range(start, stop):
        rng = np.random.default_rng(np.random.SeedSequence([spec.seed, i]))
        u = rng.random(_NUNIFORM)
        s = 2 * u - 1  # U(-1, 1)
        row = [v.m * (1 + k("mass") * s[0]),
               J[0, 0] * (1 + k("inertia") * s[1]), J[1, 1] * (1 + k("inertia") * s[2]),
               J[2, 2] * (1 + k("inertia") * s[3]),
               v.b * (1 + k("b") * s[4]), v.kappa * (1 + k("kappa") * s[5])]
        q = np.array(sc.q0)
        if k("attitude") > 0:
            r = oracle_rotation(u[6:9], math.radians(k("attitude")))
            q = multiply(r, q)
            q = q / np.linalg.norm(q) * (1.0 if u[9] < 0.5 else -1.0)
        row += list(q) + [float(tilt_deg(q)[0])]
        row += list(np.array(sc.p0) + k("position") * s[10:13])
        row += list(np.array(sc.v0) + k("velocity") * s[13:16])
        row += list(np.array(sc.references[0][1]) + k("target") * s[16:19])
        row += list(amp0 * (1 + k("dist_amp") * s[19:22]))
        row += list(freq0 * (1 + k("dist_freq") * s[22:25]))
        row += [v.motor_tau + k("motor_lag") * u[25], float(min(3, int(u[26] * 4))), k("loe") * u[27],
                v.omega_max * (1 - k("omega_max") * u[28]),
                max(v.omega_min, k("omega_min") * u[29])]
        row += [k("noise_pos") * u[30], k("noise_vel") * u[31], k("noise_att") * u[32],
                k("noise_rate") * u[33], float(u[34] < k("delay"))]
        if spec.flip == "reset":
            row.append(spec.duration * u[_U_FLIP])
        out[i - start] = row
    return {name: out[:, j] for j, name in enumerate(names)}


def oracle_vectors(spec, draws):
    p = spec.params()
    v, sc = p.vehicle, p.scenario
    n = len(draws[DRAW_NAMES[0]])
    acc0 = np.empty((n, vectors.NACC))
    run = np.empty((n, vectors.NRUN))
    h = spec.h
    scen = replace(sc, disturbance=spec.disturbance)
    for i in range(n):
        d = {k: draws[k][i] for k in DRAW_NAMES}
        J = np.array(v.J)
        J[0, 0], J[1, 1], J[2, 2] = d["Jxx"], d["Jyy"], d["Jzz"]
        veh = replace(v, m=d["m"], b=d["b"], kappa=d["kappa"], J=tuple(map(tuple, J)))
        eff = np.ones(4)
        eff[int(d["loe_rotor"])] = 1.0 - d["loe"]
        s_i = replace(scen, disturbance_amplitude=(d["dist_amp_1"], d["dist_amp_2"], d["dist_amp_3"]),
                      disturbance_frequency=(d["dist_freq_1"], d["dist_freq_2"], d["dist_freq_3"]))
        thp = plant_theta(veh, s_i, eff)
        tau = d["tau_m"]
        lag = [1.0, math.exp(-h / (2 * tau)), math.exp(-h / tau)] if tau > 0 else [0.0, 0.0, 0.0]
        run[i] = np.concatenate([thp, [d["xd"], d["yd"], d["zd"]],
                                 [d["omega_min_p"], d["omega_max_p"]], lag,
                                 [d["delay"], d["noise_pos"], d["noise_vel"], d["noise_att"],
                                  d["noise_rate"]],
                                 [float(draws["t_flip"][i]) if "t_flip" in draws else 0.0]])
        x0 = np.array([d["px0"], d["py0"], d["pz0"], d["vx0"], d["vy0"], d["vz0"],
                       d["q0"], d["q1"], d["q2"], d["q3"], *sc.omega0])
        acc0[i] = vectors.initial_accumulator(x0, v.hover_rotor_speed)
    return acc0, run


@pytest.mark.parametrize("knobs, options", CASES)
def test_batched_sampling_gives_the_per_draw_oracles_bits(knobs, options):
    spec = specs.CampaignSpec(n=120, seed=3, knobs=specs.parse_knobs([knobs]), **options)
    want, got = oracle_draws(spec, 5, 117), sampling.sample_draws(spec, 5, 117)
    assert list(got) == list(want) == list(draw_names(spec))
    for name in want:
        assert got[name].tobytes() == np.asarray(want[name]).tobytes(), name
    for w, g in zip(oracle_vectors(spec, want), sampling.run_vectors(spec, want)):
        assert g.shape == w.shape and g.tobytes() == w.tobytes()


def test_plant_thetas_rows_are_plant_theta_of_each_vehicle():
    v = Vehicle(J=((0.0049, 1e-4, -2e-4), (1e-4, 0.0051, 3e-5), (-2e-4, 3e-5, 0.0088)))
    m, b, kappa = np.array([0.4, 0.5]), np.array([2.8e-5, 3.1e-5]), np.array([1e-6, 1.2e-6])
    J = np.stack([np.array(v.J) * 0.9, np.array(v.J) * 1.1])
    amp, freq = np.array([[0.1, 0.2, 0.3], [0.0, 0.5, 0.1]]), np.array([[1.0, 2.0, 3.0], [0.5, 1.5, 2.5]])
    eff = np.array([[1.0, 0.9, 1.0, 1.0], [1.0, 1.0, 1.0, 0.0]])
    for kind in ("torque", "accel", "none"):
        rows = plant_thetas(v, kind, amp, freq, eff, m=m, J=J, b=b, kappa=kappa)
        for i in range(2):
            vi = replace(v, m=float(m[i]), b=float(b[i]), kappa=float(kappa[i]), J=tuple(map(tuple, J[i])))
            si = Scenario(disturbance=kind, disturbance_amplitude=tuple(amp[i]),
                          disturbance_frequency=tuple(freq[i]))
            assert rows[i].tobytes() == plant_theta(vi, si, eff[i]).tobytes()


@pytest.mark.parametrize("name, value, needle", [
    ("amplitude", np.zeros((2, 2)), "amplitude = array(.*) must have shape \\(n, 3\\); its shape is \\(2, 2\\)"),
    ("frequency", np.array([[1.0, 1.0, 1.0], [1.0, np.nan, 1.0]]), r"frequency\[1\] = .*nan.* must be finite"),
    ("effectiveness", np.array([[1.0, 1.0, 1.0, 1.0], [1.0, -0.5, 1.0, 1.0]]),
     r"effectiveness\[1\] = .*-0\.5.* must be 4 values in \[0, 1\]"),
    ("m", np.ones(3), r"m = array\(\[1., 1., 1.\]\) must have shape \(2,\) \(the n = 2 rows of amplitude\); its shape is \(3,\)"),
    ("m", np.array([1.0 + 1j, 1.0]), r"m = .* must be real numbers, not complex128"),
    ("disturbance", "Torque", "disturbance = 'Torque' must be one of \\('none', 'torque', 'accel'\\)"),
])
def test_plant_thetas_rejects_bad_rows_naming_the_argument_and_the_row(name, value, needle):
    args = dict(disturbance="torque", amplitude=np.zeros((2, 3)), frequency=np.ones((2, 3)),
                effectiveness=np.ones((2, 4)))
    args[name] = value
    with pytest.raises(ParameterError, match="plant_thetas." + needle):
        plant_thetas(Vehicle(), **args)


def test_a_draw_that_breaks_the_vehicle_rules_still_fails_its_batch():
    """The batched assembly keeps the per-draw checks: an underpowered draw is refused
    with Vehicle's own message (the batch is then recorded as failed)."""
    spec = specs.CampaignSpec(n=3, knobs=specs.parse_knobs(["mass=0.1"]))
    draws = sampling.sample_draws(spec)
    draws["m"][1] = 10.0
    with pytest.raises(ParameterError, match="Vehicle.omega_max .*hover speed"):
        sampling.run_vectors(spec, draws)
    draws["m"][1] = 0.5
    draws["dist_freq_2"][2] = np.inf
    with pytest.raises(ParameterError, match="Scenario.disturbance_frequency"):
        sampling.run_vectors(spec, draws)


def test_run_vectors_refuses_draws_that_are_not_real_numbers():
    spec = specs.CampaignSpec(n=2)
    draws = sampling.sample_draws(spec)
    draws["m"] = draws["m"] + 1j
    with pytest.raises(ParameterError, match=r"draws\['m'\] = .* must be real numbers, not complex128"):
        sampling.run_vectors(spec, draws)


@pytest.mark.parametrize("deg", [1e-3, 1, 30, 60, 90, 170, 180])
def test_the_rotation_angle_root_is_scipys_brentq_bit_for_bit(deg):
    """:func:`_brent_root` (so that sampling imports no scipy) gives scipy.optimize.brentq's
    result to the bit on the angle CDF's inversion, and on cubics (other step patterns).
    To the bit where scipy's C is compiled without fused multiply-adds (x86-64 wheels);
    elsewhere (aarch64 builds may contract them) within the tolerance asked for."""
    import platform
    from scipy.optimize import brentq
    exact = platform.machine().lower() in ("x86_64", "amd64")
    rng = np.random.default_rng(7)
    cdf = lambda a: (a - math.sin(a)) / math.pi
    m = math.radians(deg)

    def same(f, a, b, xtol):
        got, want = _brent_root(f, a, b, xtol), brentq(f, a, b, xtol=xtol)
        assert got == want if exact else abs(got - want) <= 2 * xtol + 1e-15 * abs(want), (got, want)

    for u in rng.random(3000):
        same(lambda x, t=u * cdf(m): cdf(x) - t, 0.0, m, 1e-14)
    for c in rng.normal(size=(300, 3)) * deg:
        f = lambda x, c=c: ((x + c[0]) * x + c[1]) * x + c[2]
        if f(-1e3) * f(1e3) <= 0:
            same(f, -1e3, 1e3, 1e-12)


def test_brent_root_refuses_an_unbracketed_interval_and_gives_an_exact_end():
    with pytest.raises(ValueError, match=r"f\(1.0\) = 2.0 and f\(2.0\) = 5.0 must bracket a root"):
        _brent_root(lambda x: x * x + 1, 1.0, 2.0, 1e-14)
    assert _brent_root(lambda x: x - 1.0, 1.0, 2.0, 1e-14) == 1.0
    assert _brent_root(lambda x: x - 2.0, 1.0, 2.0, 1e-14) == 2.0


def test_sampling_an_attitude_campaign_imports_no_scipy():
    """The rotation draw was scipy.optimize.brentq: 0.7 s of imports in every worker of a
    campaign with an attitude knob (the issue's own campaign)."""
    import subprocess
    import sys
    code = ("import sys\nfrom quadsym.campaign import CampaignSpec, sampling\n"
            "spec = CampaignSpec(n=4, knobs={'attitude': 30, 'mass': 0.1})\n"
            "sampling.run_vectors(spec, sampling.sample_draws(spec))\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'scipy'))\n")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "[]"
