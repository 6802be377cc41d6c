"""quadsym campaign: the campaign loop against the simulator and constructed oracles,
determinism across backends, failure classes, statistics, and bad input."""
import json
import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from quadsym import campaign as C
from quadsym.campaign import kernel as campaign_kernel
from quadsym.campaign import loop as F, vectors as V
from quadsym.campaign import sampling
from quadsym.campaign.batches import run_batch
from quadsym import layout
from quadsym.cli import main
from quadsym.controller import controller_function
from quadsym.model import plant_rhs
from quadsym.params import Params, Vehicle
from quadsym.theta import PLANT_THETA_NAMES, Theta, controller_theta
from quadsym.simulation import simulate

BAND = C.Criteria().band


def _oracle_metrics(tr, ref, band, t_window):
    """Campaign metrics computed in numpy from a simulate() trajectory."""
    e = tr.p - ref
    h = tr.t[1] - tr.t[0]
    out = {}
    for i, a in enumerate("xyz"):
        outside = np.nonzero(np.abs(e[:, i]) > band)[0]
        out[f"t_conv_{a}"] = (tr.t[outside[-1]] + h) if outside.size else 0.0
        out[f"res_{a}"] = np.abs(e[tr.t >= t_window, i]).max()
    out["res_norm"] = np.linalg.norm(e[tr.t >= t_window], axis=1).max()
    q = tr.q
    r33 = q[:, 0] ** 2 - q[:, 1] ** 2 - q[:, 2] ** 2 + q[:, 3] ** 2
    out["peak_tilt_deg"] = math.degrees(math.acos(min(1.0, r33.min())))
    out["peak_rotor_speed"] = tr.w.max()
    out["sat_frac"] = np.mean(tr.n_clipped > 0)
    out["peak_rate"] = np.linalg.norm(tr.omega, axis=1).max()
    return out


@pytest.mark.parametrize("kernel", ["scalar", "avx2", "auto"])
def test_nominal_draw_reproduces_simulate(kernel):
    """All spreads 0, no faults: the campaign loop is the paper's closed loop, and its
    accumulated metrics equal the ones computed from simulate()'s trajectory, with
    CasADi's scalar C and with the SIMD kernels."""
    spec = C.CampaignSpec(n=2, duration=6.0, batch=4, segment=500, kernel=kernel)
    draws = C.sample_draws(spec)
    sc = Params().scenario
    assert np.allclose([draws[f"q{i}"][1] for i in range(4)], sc.q0, rtol=0, atol=0)
    assert draws["m"][1] == Vehicle().m and draws["xd"][0] == 2.0 and draws["zd"][0] == -3.0
    res = C.run_campaign(spec, C.LocalBackend(1), progress=False)
    for c in ("ft", "pd"):
        tr = simulate(controller=c, duration=6.0)
        t = res.table[c]
        np.testing.assert_allclose(t["final_pos"][0], tr.meta["x_final"][:3], rtol=0,
                                   atol=1e-14 if kernel == "scalar" else 1e-11)
        assert t["final_pos"][0].tolist() == t["final_pos"][1].tolist()
        orc = _oracle_metrics(tr, tr.ref, BAND, 6.0 - C.Criteria().window)
        assert t["converged"][0] and t["failure"][0] == "none"
        for k, v in orc.items():
            assert t[k][0] == pytest.approx(v, rel=1e-9, abs=1e-12), k
        assert t["beyond_a1_frac"][0] == 0.0


def test_nominal_trajectory_matches_simulate_sample_by_sample():
    """Sample by sample.  The two loops differ by rounding from the first sample (the
    campaign plant clips again what reaches it, so CasADi cannot fold sq(sqrt(w^2))); PD
    keeps that at 1e-14, while sig^a's infinite slope at 0 amplifies it transiently when an
    FT error component crosses zero (about 2e-6 near t = 1.6 s, back to 1e-10 after)."""
    spec = C.CampaignSpec(n=1, duration=2.0, criteria=C.Criteria(hold=0.5))
    p = spec.params()
    acc0, run = sampling.run_vectors(spec, C.sample_draws(spec))
    crit = sampling.criteria_vector(spec)
    n = spec.n_samples
    for c in ("ft", "pd"):
        ls = replace(spec.loop_spec(c), with_lag=True)  # the lagged RK4 with the lag off
        thc = controller_theta(p.vehicle, p.gains_for(c), p.config)
        A, Y = F.trajectory_function(ls, n)(acc0[0], run[0], thc, crit)
        tr = simulate(controller=c, duration=2.0)
        X = np.array(Y).T[:, :layout.NX]
        d = np.abs(X - np.column_stack([tr.p, tr.v, tr.q, tr.omega])).max(axis=1)
        if c == "pd":
            assert d.max() < 1e-13
        else:
            assert d.max() < 1e-5 and np.median(d) < 1e-13 and d[-1] < 1e-9
        dw = np.abs(np.array(Y).T[:, layout.NX:] - tr.w).max(axis=1)
        assert np.median(dw) < 1e-10 and dw.max() < (1e-9 if c == "pd" else 1e-1)


def _fault_spec(**kw):
    knobs = dict(mass=0.1, inertia=0.2, b=0.05, kappa=0.05, attitude=180, position=1.0,
                 velocity=0.5, target=1.0, dist_amp=0.5, dist_freq=0.3, motor_lag=0.03, loe=0.3,
                 omega_max=0.2, omega_min=50.0, noise_pos=0.01, noise_vel=0.02, noise_att=0.005,
                 noise_rate=0.01, delay=0.5)
    return C.CampaignSpec(**{**dict(n=7, seed=11, duration=1.5, knobs=knobs, disturbance="accel",
                                    batch=3, segment=500, criteria=C.Criteria(hold=0.5)), **kw})


def _same(a, b):
    for c in a.table:
        for k, v in a.table[c].items():
            v2 = b.table[c][k]
            if v.dtype == object:
                assert list(v) == list(v2), (c, k)
            else:
                np.testing.assert_array_equal(v, v2, err_msg=f"{c} {k}")


@pytest.mark.slow
def test_same_seed_same_results_on_1_and_2_local_workers(tmp_path):
    """Every knob on (7 draws in batches of 3, so a padded batch): bit-identical tables
    on 1 and 2 local worker processes, also through the command line (--workers).  The
    Dask backend against real scheduler and worker processes: tests/test_campaign_cluster.py."""
    spec = _fault_spec()
    r1 = C.run_campaign(spec, C.LocalBackend(1), progress=False)
    r2 = C.run_campaign(spec, C.LocalBackend(2), progress=False)
    _same(r1, r2)
    assert not any(r1.table["ft"]["error"])
    # the faults are really drawn and flown: a different seed gives different numbers
    r3 = C.run_campaign(replace(spec, seed=12), C.LocalBackend(1), progress=False)
    assert not np.array_equal(r1.table["ft"]["peak_rate"], r3.table["ft"]["peak_rate"])
    assert r1.draws["delay"].sum() > 0 and (r1.draws["tau_m"] > 0).all()
    # the draws the runner sampled batch by batch are those of sample_draws over all N
    for k, v in C.sample_draws(spec).items():
        np.testing.assert_array_equal(r1.draws[k], v, err_msg=k)
    base = ["campaign", "-n", "7", "--seed", "11", "--duration", "1.5", "--disturbance", "accel",
            "--batch", "3", "--hold", "0.5", "--knob", ",".join(f"{k}={v}" for k, v in spec.knobs), "--no-plots",
            "--quiet"]
    assert main(base + ["--workers", "2", "--out-dir", str(tmp_path / "a")]) == 0
    assert main(base + ["--workers", "1", "--out-dir", str(tmp_path / "b")]) == 0
    a = (tmp_path / "a" / "runs.csv").read_text()
    assert a == (tmp_path / "b" / "runs.csv").read_text()
    assert len(a.splitlines()) == 1 + 2 * 7
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["controllers"]["ft"]["n"] == 7 and "success_diff_ci95" in s["paired"]


@pytest.mark.slow
def test_simd_kernels_agree_with_the_scalar_kernel():
    """Every knob on: the SIMD kernels (fast-math, FMA, libmvec) give the scalar kernel's
    classes and convergence samples, and its numbers to rounding."""
    knobs = dict(mass=0.02, inertia=0.2, attitude=45, position=0.5, target=0.5, dist_amp=0.5,
                 motor_lag=0.02, loe=0.05, omega_max=0.1, noise_pos=0.002, noise_rate=0.005,
                 delay=0.5)
    spec = C.CampaignSpec(n=12, seed=5, duration=6.0, knobs=knobs, disturbance="accel", batch=8,
                          segment=500, criteria=C.Criteria(hold=1.0, band=0.1))
    ref = C.run_campaign(replace(spec, kernel="scalar"), C.LocalBackend(1), progress=False)
    assert ref.table["ft"]["converged"].any()
    for kernel in sorted({"avx2", campaign_kernel.resolve_kernel("auto")} - {"scalar"}):
        r = C.run_campaign(replace(spec, kernel=kernel), C.LocalBackend(1), progress=False)
        for c in ("ft", "pd"):
            a, b = ref.table[c], r.table[c]
            assert list(a["failure"]) == list(b["failure"]), (kernel, c)
            np.testing.assert_array_equal(a["t_conv"], b["t_conv"])
            for k in ("peak_tilt_deg", "peak_rotor_speed", "sat_frac", "res_norm", "peak_rate", "final_pos"):
                np.testing.assert_allclose(b[k], a[k], rtol=1e-9, atol=1e-9, err_msg=f"{kernel} {c} {k}")


def test_the_simd_kernel_has_its_batch_built_in_and_refuses_another():
    """The batch B is a constant of the kernel's C (constant strides); a call with another
    B returns 2 before touching memory, which the wrapper raises."""
    import ctypes
    spec = C.CampaignSpec(n=4, duration=0.5, batch=4, segment=100, criteria=C.Criteria(hold=0.1))
    ls = replace(spec.loop_spec("pd"), kernel="avx2")
    assert "const long B = 4;" in campaign_kernel.kernel_source(ls)
    fn = campaign_kernel._library(ls)
    acc, tmp = np.zeros((V.NACC, 8)), np.zeros((V.NACC, 8))
    run, crit = np.zeros((V.NRUN, 8)), np.zeros(len(V.CRITERIA_NAMES))
    thc = spec.theta_c("pd")
    ptr = lambda a: a.ctypes.data_as(ctypes.c_void_p)  # noqa: E731
    assert fn(ptr(acc), ptr(tmp), ptr(run), ptr(thc), ptr(crit), None, 8, 1) == 2
    assert not acc.any() and not tmp.any()


def test_loading_the_simd_kernel_leaves_the_process_fp_mode_alone():
    """A -ffast-math shared object linked with crtfastmath.o would switch the whole
    process to flush-to-zero on load (and change every later computation)."""
    import subprocess
    import sys
    code = ("import numpy as np; from quadsym import campaign as C; from quadsym.campaign import kernel; "
            "s = C.CampaignSpec(n=1, duration=1.0, criteria=C.Criteria(hold=0.5), kernel='avx2'); "
            "t = np.array([5e-324]); a = (t * 1.0)[0]; "
            "kernel.batch_callable(s.loop_spec('pd')); print(a, (t * 1.0)[0])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["5e-324", "5e-324"]  # (a fresh process: FTZ off before and after)


def _constructed():
    v = Vehicle()
    spec = C.CampaignSpec(n=7, duration=8.0, batch=4, segment=200)
    d = {k: x.copy() for k, x in C.sample_draws(spec).items()}
    d["m"][1] *= 3.0                                     # cannot carry itself: falls
    d["q0"][2], d["q1"][2], d["q2"][2], d["q3"][2] = 0.0, 1.0, 0.0, 0.0   # upside down
    d["omega_max_p"][3] = v.hover_rotor_speed            # thrust-to-weight 1 at best
    d["Jxx"][4] = 1e-9       # the smallest plausible inertia (quadsym.plausible): diverges
                             # in the first step (1e-300, which overflowed, is now refused)
    d["px0"][5] = np.nan                                 # a broken initial state
    d["m"][6] *= 1.1                                     # no integral action: z offset
    return spec, d


@pytest.mark.slow
def test_failure_classes_from_constructed_cases():
    spec, d = _constructed()
    r = C.run_campaign(spec, C.LocalBackend(1), progress=False, draws=d)
    # over 3 s and with a wider divergence bound the rotor-limited vehicle is "saturated"
    # (all four rotors at their limit, so the tilt stays at its initial 42 deg), and a
    # 1 s motor lag flips the vehicle over in flight ("attitude")
    spec_w = replace(spec, duration=3.0, criteria=C.Criteria(hold=1.0, div_pos=1e4))
    dw = {k: x.copy() for k, x in d.items()}
    for i in range(4):
        dw[f"q{i}"][2] = d[f"q{i}"][0]
    dw["tau_m"][2] = 1.0
    rw = C.run_campaign(spec_w, C.LocalBackend(1), progress=False, draws=dw)
    # upside down for 0.4 s: it has not yet come back inside Assumption 1 ("attitude")
    rs = C.run_campaign(replace(spec, duration=0.4, criteria=C.Criteria(hold=0.1)),
                        C.LocalBackend(1), progress=False, draws=d)
    for c in ("ft", "pd"):
        t = r.table[c]
        assert list(t["failure"]) == ["none", "diverged", "not_converged", "diverged", "diverged",
                                      "numerical", "not_converged"], c
        assert 0 < t["t_stop"][1] < 8.0 and t["t_stop"][5] == 0.0 and t["t_stop"][4] == 1e-3
        # a start upside down that is recovered from is not a failure of Assumption 1 in flight
        assert t["peak_tilt_deg"][2] == pytest.approx(180.0) and t["beyond_a1_frac"][2] > 0
        assert t["a1_exit_frac"][2] == 0.0
        assert np.isnan(t["t_conv"][1:]).all() and t["t_conv"][0] > 0
        tw = rw.table[c]
        assert tw["failure"][3] == "saturated" and tw["sat_frac"][3] >= 0.5
        assert tw["peak_rotor_speed"][3] == Vehicle().hover_rotor_speed
        assert tw["peak_tilt_deg"][3] == pytest.approx(t["peak_tilt_deg"][0])
        assert tw["failure"][2] == "attitude" and tw["a1_exit_frac"][2] > 0  # flipped, stays over
        # the 3x heavier vehicle sinks without saturating: (16) bounds mu_z (Remark 2), so
        # the thrust command m_nom (g - mu_z) stays below what the rotors can give
        assert tw["failure"][1] == "not_converged" and tw["sat_frac"][1] == 0.0
        assert rs.table[c]["failure"][2] == "attitude" and rs.table[c]["beyond_a1_frac"][2] == 1.0


def test_heavier_vehicle_settles_at_the_hand_computed_offset():
    """No integral action: with m = 1.1 m_nom the hover needs mu_z = -0.1 g, so
    K_pz e_z = 0.1 g (PD) and K_pz e_z^alpha_1 = 0.1 g (FT, inside sat's linear range)."""
    spec = C.CampaignSpec(n=1, duration=20.0)
    d = {k: x.copy() for k, x in C.sample_draws(spec).items()}
    d["m"][0] *= 1.1
    r = C.run_campaign(spec, C.LocalBackend(1), progress=False, draws=d)
    ez = {c: r.table[c]["final_pos"][0][2] - d["zd"][0] for c in ("ft", "pd")}
    g, kpz = Vehicle().g, Params().gains.K_p[2]
    assert ez["pd"] == pytest.approx(0.1 * g / kpz, rel=1e-9)
    assert ez["ft"] == pytest.approx((0.1 * g / kpz) ** (1 / Params().gains.alpha_1), rel=1e-3)
    for c in ("ft", "pd"):
        assert r.table[c]["failure"][0] == "not_converged"
        assert r.table[c]["res_z"][0] == pytest.approx(ez[c], rel=1e-3)


def test_a_batch_that_raises_is_recorded_not_raised():
    spec = C.CampaignSpec(n=2, duration=1.0, batch=2, criteria=C.Criteria(hold=0.5))
    acc0, run = sampling.run_vectors(spec, C.sample_draws(spec))
    crit = sampling.criteria_vector(spec)
    p = spec.params()
    thc = controller_theta(p.vehicle, p.gains_for("ft"), p.config)
    acc, err = run_batch(spec.loop_spec("ft"), thc, crit, acc0[:, :-1], run, [(0, 0), (0, 1)], 1)
    assert np.isnan(acc).all() and acc.shape == (2, V.NACC)
    assert err.startswith("ValueError") and "\n" not in err
    t = C.classify(spec, acc, np.array([err, err], dtype=object))
    assert list(t["failure"]) == ["numerical", "numerical"] and list(t["error"]) == [err, err]


def test_a_batch_that_kills_its_worker_is_recorded_and_the_rest_completes(monkeypatch):
    """A native crash is simulated by os._exit in the worker (fork start: the worker
    inherits the patched kernel) for the batch holding draw 5."""
    import os
    spec = C.CampaignSpec(n=12, duration=0.5, batch=4, segment=500, criteria=C.Criteria(hold=0.1))
    d = {k: x.copy() for k, x in C.sample_draws(spec).items()}
    d["xd"][5] = 2.5
    real = campaign_kernel.batch_callable

    def crashing(ls):
        fn = real(ls)

        def call(acc, run, *rest):
            if np.any(run[:, V.RUN_PARAM_NAMES.index("xd")] == 2.5):
                os._exit(3)
            return fn(acc, run, *rest)
        return call

    ok = C.run_campaign(spec, C.LocalBackend(1), progress=False, draws=d)
    monkeypatch.setattr(campaign_kernel, "batch_callable", crashing)
    r = C.run_campaign(spec, C.LocalBackend(2, start_method="fork"), progress=False, draws=d)
    for c in ("ft", "pd"):
        t = r.table[c]
        assert list(t["failure"][4:8]) == ["numerical"] * 4
        assert all("worker process died" in e for e in t["error"][4:8])
        keep = np.r_[0:4, 8:12]
        assert list(t["failure"][keep]) == list(ok.table[c]["failure"][keep])
        np.testing.assert_array_equal(t["final_pos"][keep], ok.table[c]["final_pos"][keep])


def _step_fn(spec):
    return F.campaign_step(spec)


def test_delay_noise_and_motor_lag_against_the_controller_and_an_ode_solver():
    """Per sample: the delay buffer holds ctrl(x_k + noise_k) (controller_function on the
    true state plus the scaled noise), the motors follow the exact first-order response,
    and the lagged RK4 step converges at fourth order to scipy's solve_ivp on plant_rhs
    driven by that response."""
    from scipy.integrate import solve_ivp
    spec = C.CampaignSpec(n=1, duration=0.05, knobs=dict(motor_lag=0.02, noise_pos=0.05,
                                                         noise_rate=0.1, noise_att=0.02, delay=1.0),
                          seed=3, criteria=C.Criteria(hold=0.01))
    draws = C.sample_draws(spec)
    acc0, run = sampling.run_vectors(spec, draws)
    crit = sampling.criteria_vector(spec)
    p = spec.params()
    ls = spec.loop_spec("ft")
    assert ls.with_noise and ls.with_lag
    thc = controller_theta(p.vehicle, p.gains_for("ft"), p.config)
    n = spec.n_samples
    noise = np.random.default_rng(5).standard_normal((n, V.NNOISE))
    A, Y = F.trajectory_function(ls, n)(acc0[0], run[0], thc, crit, noise.T)
    A = np.column_stack([acc0[0], np.array(A)])  # acc_0 .. acc_n
    R = Theta(run[0], V.RUN_PARAM_NAMES)
    ctrl = controller_function(ls.structure)
    I = V.acc_index
    h = spec.h
    tau = draws["tau_m"][0]
    ref = np.array([R.xd, R.yd, R.zd])
    thp = run[0][:len(PLANT_THETA_NAMES)]
    xs = ca.SX.sym("x", 13)
    ws = ca.SX.sym("w", 4)
    ts = ca.SX.sym("t")
    f = ca.Function("f", [xs, ws, ts], [plant_rhs(xs, ws, ts, Theta(ca.DM(thp), PLANT_THETA_NAMES))])
    ratios = []
    for k in (0, 1, 7, 30):
        x, mem = A[0:layout.NX, k], A[layout.NX:layout.NX + layout.NMEM, k]
        q = x[6:10]
        Eq = np.array([[-q[1], -q[2], -q[3]], [q[0], -q[3], q[2]], [q[3], q[0], -q[1]], [-q[2], q[1], q[0]]])
        nz = noise[k]
        xm = np.concatenate([x[0:3] + R.noise_p * nz[0:3], x[3:6] + R.noise_v * nz[3:6],
                             q + 0.5 * Eq @ (R.noise_att * nz[6:9]), x[10:13] + R.noise_rate * nz[9:12]])
        w_cmd = np.array(ctrl(xm, ref, mem, thc)[0]).ravel()
        np.testing.assert_allclose(A[I("wp1"):I("wp4") + 1, k + 1], w_cmd, rtol=1e-13)
        w_tgt = np.clip(A[I("wp1"):I("wp4") + 1, k], R.omega_min_p, R.omega_max_p)  # delayed
        wm = A[I("wm1"):I("wm4") + 1, k]
        np.testing.assert_allclose(A[I("wm1"):I("wm4") + 1, k + 1],
                                   w_tgt + (wm - w_tgt) * math.exp(-h / tau), rtol=1e-13)
        sol = solve_ivp(lambda s, y: np.array(f(y, w_tgt + (wm - w_tgt) * math.exp(-s / tau), k * h + s)).ravel(),
                        (0, h), x, rtol=1e-13, atol=1e-15, method="DOP853")
        xe = sol.y[:, -1]
        xe[6:10] /= np.linalg.norm(xe[6:10])
        err = []
        for ss in (1, 2):  # RK4 with the exact motor response: error / 2^4 per halving
            A1, _ = F.trajectory_function(replace(ls, structure=replace(ls.structure, substeps=ss)), 1)(A[:, k], run[0], thc, crit, noise[k])
            err.append(np.abs(np.array(A1).ravel()[0:13] - xe).max())
            if ss == 1:
                assert np.array(A1).ravel().tolist() == A[:, k + 1].tolist()
        assert err[0] < 1e-9, err
        if err[0] > 1e-12:  # (at k = 0 the delayed input is the constant hover speed)
            ratios.append(err[0] / err[1])
    assert len(ratios) >= 2 and all(10 < r < 24 for r in ratios), ratios


def test_attitude_sampler_is_haar_uniform_and_draws_do_not_depend_on_n():
    rng = np.random.default_rng(0)
    q = np.array([sampling._random_rotation(rng.random(3), math.pi) for _ in range(4000)])
    cos_angle = 2 * q[:, 0] ** 2 - 1
    assert cos_angle.mean() == pytest.approx(-0.5, abs=0.03)        # E[cos a] = -1/2 (Haar)
    assert np.mean(cos_angle < 0) == pytest.approx(1 - (math.pi / 2 - 1) / math.pi, abs=0.03)
    q45 = np.array([sampling._random_rotation(rng.random(3), math.radians(45)) for _ in range(200)])
    assert (2 * np.arccos(np.clip(q45[:, 0], -1, 1)) <= math.radians(45) + 1e-12).all()
    knobs = dict(mass=0.2, attitude=180)
    d5 = C.sample_draws(C.CampaignSpec(n=5, seed=4, knobs=knobs))
    d3 = C.sample_draws(C.CampaignSpec(n=3, seed=4, knobs=knobs))
    assert all(np.array_equal(d5[k][:3], d3[k]) for k in C.DRAW_NAMES)
    m = C.sample_draws(C.CampaignSpec(n=300, knobs=knobs))["m"] / Vehicle().m
    assert 0.8 <= m.min() < 0.85 and 1.15 < m.max() <= 1.2
    sign = C.sample_draws(C.CampaignSpec(n=300, knobs=knobs))["q0"]
    assert 0.35 < np.mean(sign < 0) < 0.65                          # both quaternion signs


def test_wilson_and_newcombe_intervals():
    # Wilson: 0/8 -> upper z^2/(n + z^2); 8/8 symmetric; 5/10 by hand
    z = 1.959963984540054
    assert C.wilson(0, 8) == pytest.approx((0.0, z * z / (8 + z * z)))
    lo, hi = C.wilson(5, 10)
    assert (lo, hi) == pytest.approx((0.2365930, 0.7634070), abs=1e-6)
    # Newcombe (1998) table II example: a=8, b=5, c=... no discordance -> CI contains 0
    lo, hi = C.newcombe_paired(10, 3, 3, 4)
    assert lo < 0 < hi and lo == pytest.approx(-hi, abs=1e-12)
    lo, hi = C.newcombe_paired(30, 15, 1, 4)
    assert 0 < lo < 0.28 < hi


@pytest.mark.parametrize("argv, needle", [
    (["-n", "0", "--knob", "mass=0.1"], "must be an integer >= 1"),
    (["-n", "4", "--knob", "wind=1"], "unknown knob 'wind'"),
    (["-n", "4", "--knob", "mass=-0.1"], "must be >= 0"),
    (["-n", "4", "--knob", "mass=1.5"], "must be < 1"),
    (["-n", "4", "--knob", "dist_amp=0.2"], "need --disturbance"),
    (["-n", "4", "--knob", "mass=0.1", "--scheduler", "tcp://127.0.0.1:9"], "unreachable"),
    (["-n", "2", "--knob", "mass=0.1", "--duration", "1e9"], "samples per run must be <= 5,000,000"),
    (["-n", "2", "--knob", "mass=0.1", "--duration", "1e300", "--rate", "1e300"],
     "--rate 1e+300 with the defaults: ControllerConfig.rate_hz = 1e+300 Hz must be in [1, 1e+06]"),
    (["-n", "2", "--knob", "mass=0.1", "--duration", "1e300"], "samples per run must be <= 5,000,000"),
    (["-n", "4"], "no --knob > 0 given"),
    (["-n", "4", "--knob", "mass=0,attitude=0"], "no --knob > 0 given"),
    (["-n", "1000000000", "--knob", "mass=0.1"], "of memory and the machine has"),
])
def test_bad_input_exits_2_with_one_line_before_any_work(argv, needle, tmp_path, capsys):
    out = tmp_path / "out"
    try:
        code = main(["campaign", "--out-dir", str(out), "--quiet", *argv])
    except SystemExit as exc:  # argparse-level errors
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert needle in err and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_cli_writes_tables_summary_and_plots(tmp_path, capsys):
    out = tmp_path / "c"
    assert main(["campaign", "-n", "3", "--duration", "3", "--knob", "attitude=30,loe=0.2",
                 "--workers", "1", "--out-dir", str(out)]) == 0
    cap = capsys.readouterr()
    assert "wrote runs.csv" in cap.out and "6/6 runs" in cap.err  # the progress bar, on stderr
    names = sorted(p.name for p in out.iterdir())
    assert names == ["histograms.png", "manifest.json", "runs.csv", "success_vs_knobs.png",
                     "summary.json", "summary.md"]
    s = json.loads((out / "summary.json").read_text())
    r = s["controllers"]["pd"]
    assert sum(r["failures"].values()) == 3 and r["converged"] == r["failures"]["none"]
    assert "| FT |" in (out / "summary.md").read_text()


@pytest.mark.parametrize("fn", [C.run_campaign, C.CampaignSpec, C.Criteria, C.LocalBackend,
                                C.DaskBackend, C.write_outputs])
def test_every_public_argument_is_documented(fn):
    import inspect
    doc = inspect.getdoc(fn)
    for name in inspect.signature(fn).parameters:
        assert f"\n{name} :" in doc, f"{fn.__name__} does not document {name!r}"


def test_campaign_comes_in_through_the_entry_point_group_and_no_cycle():
    """quadsym.cli does not import the campaign (it is the entry point ``campaign`` of
    ``quadsym.commands``, loaded by the parser on demand); the campaign imports neither
    codegen nor analysis."""
    import ast
    import subprocess
    import sys
    from importlib.metadata import entry_points
    from pathlib import Path
    eps = {e.name: e.value for e in entry_points(group="quadsym.commands")}
    assert eps["campaign"] == "quadsym.campaign.command:register"
    code = ("import sys, quadsym.cli; print(sorted(m for m in sys.modules if m.startswith('quadsym.campaign'))); "
            "quadsym.cli.build_parser(); print('quadsym.campaign.command' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split("\n")[:2] == ["[]", "True"]
    src = Path(C.__file__).parent
    cli = ast.parse((src.parent / "cli.py").read_text())
    for node in ast.walk(cli):
        if isinstance(node, ast.ImportFrom):
            assert "campaign" not in (node.module or ""), "quadsym/cli.py imports the campaign"
    for path in src.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) and node.level == 0 else [])
            for n in names:
                assert n.split(".")[0] not in ("quadsym_codegen", "quadsym_analysis", "codegen", "analysis"), f"{path.name} imports {n}"


def test_the_summary_statistics_without_scipy_equal_scipys():
    """The t quantile and the exact McNemar test are computed without scipy (a campaign
    then loads no scipy.stats): oracle scipy.stats, to 1e-11 and 1e-13 relative."""
    from scipy import stats
    from quadsym.campaign.statistics import binomial_test_half, student_t_quantile
    for df in (1, 2, 3, 5, 10, 31, 100, 1000, 100000):
        np.testing.assert_allclose(student_t_quantile(0.975, df), stats.t.ppf(0.975, df), rtol=1e-11)
    for n in (1, 2, 7, 40, 333):
        for b in range(0, n + 1, max(1, n // 9)):
            np.testing.assert_allclose(binomial_test_half(b, n), stats.binomtest(b, n, 0.5).pvalue,
                                       rtol=1e-13)


def test_a_campaign_loads_no_scipy_and_no_matplotlib(tmp_path):
    """With its figures: they are drawn with Pillow (quadsym.charts), matplotlib's import
    alone costing more than the campaign's whole fixed cost."""
    import subprocess
    import sys
    code = ("import sys\nfrom quadsym.cli import main\n"
            f"main(['campaign', '-n', '2', '--knob', 'mass=0.1', '--duration', '3', '--workers', '1',"
            f" '--quiet', '--out-dir', {str(tmp_path / 'c')!r}])\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('scipy', 'matplotlib')))\n")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "[]"
    assert (tmp_path / "c" / "histograms.png").exists()


@pytest.mark.slow
@pytest.mark.machine(campaign_kernel.resolve_kernel("auto") != "scalar",
                     "no SIMD kernel on this machine: the scalar kernel is CasADi's own code")
def test_a_campaign_whose_kernels_are_cached_imports_no_casadi(tmp_path):
    """A warm campaign loads its compiled kernels without building them: the command's
    process imports neither CasADi (about 30 ms) nor the expression builders, whether it
    flies in this process (one batch) or on a pool of two (two batches of one draw); nor
    does the fork server's preload, which every local worker inherits."""
    import subprocess
    import sys
    from quadsym.campaign.pool import FORK_SERVER_PRELOAD
    shown = ("print(sorted(m for m in sys.modules if m.split('.')[0] == 'casadi' or m in\n"
             "             ('quadsym.controller', 'quadsym.horizon', 'quadsym.campaign.loop')))\n")
    code = ("import sys\nfrom quadsym.cli import main\n"
            "main(['campaign', '-n', '2', '--batch', sys.argv[1], '--knob', 'mass=0.1', '--duration', '3',"
            " '--workers', '2', '--no-plots', '--quiet', '--out-dir', sys.argv[2]])\n" + shown)
    loaded = []
    # the first two runs build the kernels if the cache has none (the batch is built in)
    for i, batch in enumerate(("2", "1", "2", "1")):
        res = subprocess.run([sys.executable, "-c", code, batch, str(tmp_path / f"c{i}")],
                             capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
        loaded.append(res.stdout.strip().splitlines()[-1])
    preload = subprocess.run([sys.executable, "-c", "import sys\n" + "".join(
        f"import {m}\n" for m in FORK_SERVER_PRELOAD) + shown], capture_output=True, text=True, timeout=300)
    assert preload.returncode == 0, preload.stderr
    assert loaded[2:] + [preload.stdout.strip()] == ["[]", "[]", "[]"], loaded


def test_success_plot_axes_name_what_is_plotted_in_its_unit():
    """A relative knob draws the true value: the mass axis is in kg, not 'relative'."""
    from quadsym.campaign.report import KNOB_AXES
    from quadsym.campaign.sampling import draw_names
    assert set(KNOB_AXES) == set(C.KNOBS)
    assert KNOB_AXES["mass"] == ("m", "true mass m (kg)")
    names = set(draw_names(C.CampaignSpec(n=1, knobs={"mass": 0.1})))
    assert all(col is None or col in names for col, _ in KNOB_AXES.values())


def test_the_campaign_benchmark_runs_and_prints_its_best_of_repeat():
    """``python -m quadsym.campaign.bench`` as a user runs it, tiny: it prints the best of
    ``--repeat`` runs per figure, and refuses a repeat below 1 in one line."""
    import subprocess
    import sys
    args = [sys.executable, "-m", "quadsym.campaign.bench", "--flights", "4", "--scaling-flights", "4",
            "--duration", "3", "--repeat", "2"]
    p = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "best of 2" in p.stdout and "identical results: True" in p.stdout
    assert "full: 4 flights" in p.stdout
    p = subprocess.run(args[:-1] + ["0"], capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "--repeat = 0 must be >= 1" in p.stderr
