"""Where finite-time precision is lost: the ultimate bound of the flown loop against each cause.

The finite-time loop does not converge to zero when flown: it ends in a residual
oscillation.  Here each candidate cause is varied alone, FT and PD, undisturbed and with
section 4.2's disturbance (as an angular acceleration), and the *ultimate bound* is
measured on the window ``[t_window, duration)`` of the first reference segment of (53):

* ``pos_x``, ``pos_y``, ``pos_z``: max |p_i - p_d,i| (m);
* ``att``: max |e_v| of the quaternion error (29) the controller used (dimensionless);
* ``rate``: max |Omega_e| = |Omega - C Omega_d| (30) (rad/s).

Factors (:data:`FACTORS`): the controller rate, the command-filter bandwidth, the Omega_d
mode, and -- through the plant-side fault terms of the closed loop -- first-order motor
lag, a one-sample actuation delay and measurement noise, where the simulator offers them.
Each continuous factor's bounds are fitted by ``bound ~ x^p`` (least squares in log-log;
r^2 given) and set beside the exponent that homogeneity predicts
(:func:`predicted_exponents`).
"""
from dataclasses import replace

import numpy as np

from quadsym.params import CONTROLLERS, FILTER_MODE, NO_DISTURBANCE, OMEGA_D_MODES, Params

#: Measured quantities, in order, with units.
QUANTITIES = {"pos_x": "m", "pos_y": "m", "pos_z": "m", "att": "1", "rate": "rad/s"}
#: Factors: name -> unit, values, and how a value changes the run.
FACTORS = {
    "rate_hz": dict(unit="Hz", values=(100.0, 200.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0, 16000.0),
                    kind="sampling"),
    "filter_wn": dict(unit="rad/s", values=(5.0, 8.0, 10.0, 15.0, 20.0, 30.0, 50.0),
                      kind="parasitic"),
    "omega_d": dict(unit="mode", values=OMEGA_D_MODES,
                    kind="categorical"),
}
#: Plant-side fault factors, flown through the campaign's fault loop (quadsym.campaign.loop):
#: factor -> (draw column, campaign knob, values).  Only the position residuals are
#: measured there (the campaign accumulates max |p_i - p_d,i| over the window).
FAULT_FACTORS = {
    "motor_lag": dict(unit="s", values=(0.001, 0.002, 0.005, 0.01, 0.02, 0.05),
                      kind="parasitic", column="tau_m", knob="motor_lag"),
    "delay": dict(unit="samples", values=(0.0, 1.0), kind="categorical", column="delay",
                  knob="delay"),
    "noise_pos": dict(unit="m", values=(1e-6, 1e-5, 1e-4, 1e-3), kind="noise",
                      column="noise_pos", knob="noise_pos"),
}
FACTORS.update({k: {kk: v[kk] for kk in ("unit", "values", "kind")} for k, v in FAULT_FACTORS.items()})
DURATION_S = 20.0
T_WINDOW_S = 12.0


def _run_kwargs(params, factor, value, controller, disturbance):
    kw = dict(controller=controller, disturbance=disturbance, duration=DURATION_S, params=params)
    cfg = params.config
    if factor == "rate_hz":
        kw["rate_hz"] = float(value)
    elif factor == "filter_wn":
        kw["params"] = replace(params, config=replace(cfg, filter_wn=float(value), omega_d=FILTER_MODE))
        kw["rate_hz"] = cfg.rate_hz
    elif factor == "omega_d":
        kw["omega_d"] = value
        kw["rate_hz"] = cfg.rate_hz
    else:
        raise ValueError(f"factor = {factor!r} must be one of {tuple(FACTORS)}")
    return kw


def flight_cost(tr):
    """What a run costs: peak tilt after the first second (deg) and clipped rotor-samples."""
    from quadsym.quaternion_numpy import tilt_deg
    return dict(peak_tilt_deg=float(tilt_deg(tr.q[tr.t >= 1.0]).max()),
                clipped_samples=int(tr.n_clipped.sum()))


def ultimate_bound(tr, t_window=T_WINDOW_S):
    """The quantities of :data:`QUANTITIES` over the samples t >= ``t_window`` of ``tr``."""
    from quadsym_analysis.lyapunov_checks import trajectory_states
    sel = tr.t >= t_window
    if not sel.any():
        raise ValueError(f"t_window = {t_window!r} s is after the last sample ({tr.t[-1]:g} s)")
    e = np.abs(tr.p[sel] - tr.ref[sel])
    Xa, _ = trajectory_states(tr)
    return dict(pos_x=float(e[:, 0].max()), pos_y=float(e[:, 1].max()), pos_z=float(e[:, 2].max()),
                att=float(np.linalg.norm(Xa[sel, 1:4], axis=1).max()),
                rate=float(np.linalg.norm(Xa[sel, 4:7], axis=1).max()))


def fit_power_law(x, y, floor=1e-14):
    """``(p, r2)`` of ``y ~ x^p`` by least squares in log-log; points with y <= floor are
    left out (a PD loop decays below any floor; such a fit is None)."""
    x = np.asarray(x, float)
    y = np.array([np.nan if v is None else v for v in y], float)
    keep = np.isfinite(y) & (y > floor)
    if keep.sum() < 3:
        return None, None
    lx, ly = np.log(x[keep]), np.log(y[keep])
    p, c = np.polyfit(lx, ly, 1)
    res = ly - (p * lx + c)
    tot = ly - ly.mean()
    r2 = 1.0 - float(res @ res) / float(tot @ tot) if float(tot @ tot) > 0 else 1.0
    return float(p), float(r2)


def predicted_exponents(gains):
    """Exponents of ``bound ~ x^p`` that homogeneity predicts, per factor and quantity (FT).

    The position loop (16) in its error coordinates, e'' = -K_p sig^a1(e) - K_d sig^a2(e'),
    is homogeneous of degree kappa_p = alpha_1 - 1 with weights (2, 1 + alpha_1) for
    (e, e'); the attitude loop (32) near e = 1 of degree kappa_a = r with weights (1, r_2)
    for (e_v, Omega_e) (:func:`quadsym_analysis.linearize.homogeneity`).  A homogeneous loop of
    degree kappa < 0 perturbed on a time scale tau (a sampling period, or a parasitic
    time constant such as the command filter's 1/wn or a motor lag) has an ultimate bound
    |x_i| ~ tau^(w_i / -kappa) (Levant 2005; Bernuau et al. 2014): the time has weight
    -kappa.  For the rate (tau = 1/rate) and the filter (tau = 1/wn) the exponent in the
    factor itself is therefore -w_i/-kappa.  Assumptions: each loop is taken alone (the
    cascade couples them: an attitude residual tilts the thrust and acts on the position
    loop as a disturbance of size ~ 2 g |e_v|, giving |e| ~ |e_v|^(w_e / (w_e + 2 kappa_p))
    -- the ``cascade`` entries); the perturbation is the only one (all others vanish).
    PD (degree 0, linear) has no finite-time limit cycle: its undisturbed residual decays
    below any floor (no exponent); disturbed, its bound is set by the disturbance, to first
    order independent of the time scale (exponent 0).
    """
    a1, r, r2 = gains.alpha_1, gains.r, gains.r_2
    kp, ka = a1 - 1.0, r
    w_e, w_de = 2.0, 1.0 + a1
    pos_tau = w_e / -kp                       # position bound ~ tau^pos_tau
    att_tau, rate_tau = 1.0 / -ka, r2 / -ka
    cascade = att_tau * w_e / (w_e + 2 * kp)  # position via the attitude residual
    per_tau = dict(pos_x=pos_tau, pos_y=pos_tau, pos_z=pos_tau, att=att_tau, rate=rate_tau)
    out = {}
    for f, spec in FACTORS.items():
        if spec["kind"] == "categorical":
            continue
        if spec["kind"] == "noise":     # a measurement error eps of the position: |e| ~ eps
            out[f] = dict(ft=dict(pos_x=1.0, pos_y=1.0, pos_z=1.0), ft_cascade=None, pd=None)
            continue
        # tau = 1/rate, tau = 1/wn: the exponent in the factor is minus that in tau; a
        # motor lag is the time constant tau itself
        sign = 1.0 if f == "motor_lag" else -1.0
        out[f] = dict(ft={q: sign * v for q, v in per_tau.items()},
                      ft_cascade=dict(pos_x=sign * cascade, pos_y=sign * cascade),
                      pd=None)
    return dict(exponents=out, weights=dict(position=[w_e, w_de], attitude=[1.0, r2]),
                degrees=dict(position=kp, attitude=ka))


def fault_bounds(factor, controllers=CONTROLLERS, disturbance=NO_DISTURBANCE, seed=0):
    """Position bounds against a plant-side fault factor, through the campaign's fault loop.

    One campaign of N = len(values) constructed draws (everything nominal but the factor's
    column), flown by every controller; returns ``{controller: {quantity: [...]}}`` with
    the position residuals over the last ``DURATION_S - T_WINDOW_S`` s and None for the
    attitude and rate (which that loop does not accumulate).
    """
    from quadsym.campaign.backends import LocalBackend
    from quadsym.campaign.runner import run_campaign
    from quadsym.campaign.sampling import sample_draws
    from quadsym.campaign.spec import CampaignSpec, Criteria
    spec_f = FAULT_FACTORS[factor]
    values = np.array(spec_f["values"], float)
    knob_max = float(values.max()) if spec_f["knob"] != "delay" else 1.0
    spec = CampaignSpec(n=values.size, seed=seed, duration=DURATION_S, disturbance=disturbance,
                        knobs={spec_f["knob"]: knob_max}, controllers=tuple(controllers),
                        criteria=Criteria(window=DURATION_S - T_WINDOW_S))
    nominal = CampaignSpec(n=1, seed=seed, duration=DURATION_S, disturbance=disturbance,
                           knobs={spec_f["knob"]: knob_max})
    base = {k: np.repeat(np.asarray(v, float), values.size)
            for k, v in sample_draws(nominal).items()}
    for k in ("tau_m", "delay", "noise_pos", "noise_vel", "noise_att", "noise_rate"):
        base[k] = np.zeros(values.size)      # only the factor's own column is non-zero
    base[spec_f["column"]] = values
    res = run_campaign(spec, LocalBackend(1), progress=False, draws=base)
    out = {}
    for c, t in res.table.items():
        out[c] = {q: ([float(v) for v in t[f"res_{q[-1]}"]] if q.startswith("pos") else
                      [None] * values.size) for q in QUANTITIES}
        out[c]["peak_tilt_deg"] = [float(v) for v in t["peak_tilt_deg"]]
        out[c]["clipped_samples"] = [None] * values.size
    return out


def measure(params=None, factors=tuple(FACTORS), controllers=CONTROLLERS,
            disturbances=(NO_DISTURBANCE, "accel"), progress=None):
    """Fly every (factor value, controller, disturbance) and return the ``factors`` list of
    precision.json (see :mod:`quadsym_analysis.precision_report`)."""
    from quadsym.simulation import prebuild, simulate
    params = Params() if params is None else params
    sim_factors = [f for f in factors if f not in FAULT_FACTORS]
    runs = [(f, v, c, d) for f in sim_factors for v in FACTORS[f]["values"]
            for c in controllers for d in disturbances]
    kws = [_run_kwargs(params, *r) for r in runs]
    prebuild(kws)
    bounds = {}
    for i, ((f, v, c, d), kw) in enumerate(zip(runs, kws), 1):
        if progress:
            progress(f"[{i}/{len(runs)}] precision {f}={v} controller={c} disturbance={d}")
        tr = simulate(**kw)
        b = ultimate_bound(tr)
        b.update(flight_cost(tr))
        bounds.setdefault(f, {}).setdefault(d, {}).setdefault(
            c, {q: [] for q in (*QUANTITIES, "peak_tilt_deg", "clipped_samples")})
        for q in b:
            bounds[f][d][c][q].append(b[q])
    for f in factors:
        if f in FAULT_FACTORS:
            for d in disturbances:
                if progress:
                    progress(f"precision {f} (campaign fault loop) disturbance={d}")
                bounds.setdefault(f, {})[d] = fault_bounds(f, controllers, d)
    pred = predicted_exponents(params.gains)["exponents"]
    out = []
    for f in factors:
        spec = FACTORS[f]
        for d in disturbances:
            entry = dict(factor=f, unit=spec["unit"], kind=spec["kind"], disturbance=d,
                         values=list(spec["values"]), bounds=bounds[f][d], fit={},
                         predicted_exponent={})
            if spec["kind"] != "categorical":
                for c in controllers:
                    entry["fit"][c] = {}
                    for q in QUANTITIES:
                        p, r2 = fit_power_law(spec["values"], bounds[f][d][c][q])
                        entry["fit"][c][q] = dict(exponent=p, r2=r2)
                entry["predicted_exponent"] = {
                    "ft": pred[f]["ft"] if d == "none" else None,
                    "ft_cascade": pred[f]["ft_cascade"] if d == "none" else None,
                    "pd": None if d == "none" else {q: 0.0 for q in QUANTITIES}}
                if spec["kind"] == "noise":   # noise enters PD linearly too
                    entry["predicted_exponent"]["pd"] = dict(pos_x=1.0, pos_y=1.0, pos_z=1.0)
            out.append(entry)
    return out
