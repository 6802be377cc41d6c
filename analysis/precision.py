"""Where finite-time precision is lost: the ultimate bound of the flown loop against each cause.

The finite-time loop does not converge to zero when flown: it ends in a residual
oscillation.  Here each candidate cause is varied alone, FT and PD, undisturbed and with
section 4.2's disturbance (as an angular acceleration), and the *ultimate bound* is
measured on the window ``[t_window, duration)`` of the first reference segment of (53):

* ``pos_x``, ``pos_y``, ``pos_z``: ``max |p_i - p_d,i|`` (m);
* ``att``: ``max |e_v|`` of the quaternion error (29) the controller used (dimensionless);
* ``rate``: ``max |Omega_e| = |Omega - C Omega_d|`` (30) (rad/s).

Factors (:data:`FACTORS`): the controller rate, the command-filter bandwidth and the
Omega_d mode, flown by :func:`quadsym.simulation.simulate`; and first-order motor lag, a
one-sample actuation delay and position noise (:data:`FAULT_FACTORS`), flown through the
campaign's fault loop (:mod:`quadsym.campaign.loop`, the same closed-loop period with
its fault options), whose accumulator holds the same five quantities over the same
window (``res_x .. res_z``, ``res_att``, ``res_rate``; tests/test_analysis_precision.py
checks them against :func:`ultimate_bound` of a recorded trajectory).  Each continuous
factor's bounds are fitted by ``bound ~ x^p`` (least squares in log-log; r^2 given),
over all values (``fit``) and, for the fault factors, over the stated ``regime`` where
the factor dominates (``fit_regime``), with the slopes between neighbouring values
(``local_exponent``), and set beside the exponent that homogeneity predicts
(:func:`predicted_exponents`).
"""
from dataclasses import replace

import numpy as np

from quadsym.defaults import SEED, STUDY_DURATION_S
from quadsym.params import CONTROLLERS, FILTER_MODE, NO_DISTURBANCE, OMEGA_D_MODES, Params
from quadsym.validation import ParameterError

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
#: factor -> (draw column, campaign knob, values).  Every quantity is measured there: the
#: loop accumulates ``max |p_i - p_d,i|``, ``max |e_v|`` and ``max |Omega_e|`` over the window.
FAULT_FACTORS = {
    "motor_lag": dict(unit="s", values=(0.001, 0.002, 0.005, 0.01, 0.015, 0.02, 0.03, 0.05),
                      kind="parasitic", column="tau_m", knob="motor_lag", regime=(0.005, 0.03)),
    "delay": dict(unit="samples", values=(0.0, 1.0), kind="categorical", column="delay",
                  knob="delay"),
    "noise_pos": dict(unit="m", values=(1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2), kind="noise",
                      column="noise_pos", knob="noise_pos", regime=(1e-4, 1e-2)),
}
FACTORS.update({k: {kk: v[kk] for kk in ("unit", "values", "kind", "regime") if kk in v}
                for k, v in FAULT_FACTORS.items()})
#: ``regime`` (above): the values, chosen from the measurement and stated in the report,
#: over which the factor sets FT's attitude residual (above the sampling and filter
#: floors, below the loop's degradation); ``fit_regime`` is the fit over them.
DURATION_S = STUDY_DURATION_S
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
        raise ParameterError(f"factor = {factor!r} must be one of {tuple(FACTORS)}")
    return kw


def flight_cost(tr):
    """What a run costs: peak tilt after the first second (deg) and clipped rotor-samples.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A simulated run.

    Returns
    -------
    dict
        ``peak_tilt_deg`` (deg) and ``clipped_samples``.
    """
    from quadsym.quaternion_numpy import tilt_deg
    return dict(peak_tilt_deg=float(tilt_deg(tr.q[tr.t >= 1.0]).max()),
                clipped_samples=int(tr.n_clipped.sum()))


def ultimate_bound(tr, t_window=T_WINDOW_S):
    """The quantities of :data:`QUANTITIES` over the samples t >= ``t_window`` of ``tr``.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A simulated run.
    t_window : float
        Start of the window (s).

    Returns
    -------
    dict
        ``pos_x``, ``pos_y``, ``pos_z`` (m), ``att`` (dimensionless), ``rate`` (rad/s).

    Raises
    ------
    ValueError
        If ``t_window`` is after the last sample.
    """
    from quadsym_analysis.lyapunov_checks import trajectory_states
    sel = tr.t >= t_window
    if not sel.any():
        raise ParameterError(f"t_window = {t_window!r} s is after the last sample ({tr.t[-1]:g} s)")
    e = np.abs(tr.p[sel] - tr.ref[sel])
    Xa, _ = trajectory_states(tr)
    return dict(pos_x=float(e[:, 0].max()), pos_y=float(e[:, 1].max()), pos_z=float(e[:, 2].max()),
                att=float(np.linalg.norm(Xa[sel, 1:4], axis=1).max()),
                rate=float(np.linalg.norm(Xa[sel, 4:7], axis=1).max()))


def fit_power_law(x, y, floor=1e-14):
    """``(p, r2)`` of ``y ~ x^p`` by least squares in log-log; points with y <= floor are
    left out (a PD loop decays below any floor; such a fit is None).

    Parameters
    ----------
    x : array_like
        Factor values (unit of the factor).
    y : sequence of float or None
        Bounds at those values (unit of the quantity); None entries are left out.
    floor : float
        Bounds at or below it are left out (unit of the quantity).

    Returns
    -------
    tuple
        (p, r2): the exponent and the coefficient of determination, or (None, None) with
        fewer than 3 points kept.
    """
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
    """Exponents of ``bound ~ x^p`` that homogeneity predicts, per factor and quantity.

    The position loop (16) in its error coordinates, e'' = -K_p sig^a1(e) - K_d sig^a2(e'),
    is homogeneous of degree kappa_p = alpha_1 - 1 with weights (2, 1 + alpha_1) for
    (e, e'); the attitude loop (32) near e = 1 of degree kappa_a = r with weights (1, r_2)
    for (e_v, Omega_e) (:func:`quadsym_analysis.linearize.homogeneity`).  A homogeneous loop of
    degree kappa < 0 perturbed on a time scale tau (a sampling period, or a parasitic
    time constant such as the command filter's 1/wn or a motor lag) has an ultimate bound
    ``|x_i| ~ tau^(w_i / -kappa)`` (Levant 2005; Bernuau et al. 2014): the time has weight
    -kappa.  For the rate (tau = 1/rate) and the filter (tau = 1/wn) the exponent in the
    factor itself is therefore -w_i/-kappa; a motor lag is tau itself.  A measurement error
    of amplitude eps on a coordinate of weight w_m leaves ``|x_i| ~ eps^(w_i / w_m)``: position
    noise (w_m = 2) gives ``|e| ~ eps``.  Assumptions: each loop is taken alone (the cascade
    couples them: an attitude residual tilts the thrust and acts on the position loop as a
    disturbance of size ~ ``2 g |e_v|``, giving ``|e| ~ |e_v|^(w_e / (w_e + 2 kappa_p))`` -- the
    ``ft_cascade`` entries of the time-scale factors); the perturbation is the only one (all
    others vanish).  Position noise reaches the attitude loop only through the cascade:
    the tilt command is mu/g with mu = e'' of weight w_e + 2 kappa_p = 2 alpha_1, so it
    moves by ~ eps^alpha_1, which perturbs the attitude loop's e_v coordinate (weight 1):
    ``|e_v| ~ eps^alpha_1``, ``|Omega_e| ~ eps^(alpha_1 r_2)`` (the ``ft_cascade`` entries of
    noise_pos).  PD (degree 0, linear) has no finite-time limit cycle: its undisturbed
    residual against a time scale decays below any floor (no exponent); every signal of a
    linear loop is proportional to a measurement noise (exponent 1); disturbed, its bound
    is set by the disturbance, to first order independent of the factor (exponent 0).
    A one-sample delay (values 0 and 1) and the Omega_d mode are categorical: no power law
    (``notes``).

    Parameters
    ----------
    gains : quadsym.params.Gains
        Gains (alpha_1, r, r_2 used).

    Returns
    -------
    dict
        ``exponents`` {factor: {ft, ft_cascade, pd}}, ``weights``, ``degrees`` and ``notes``.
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
            out[f] = dict(ft=dict(pos_x=1.0, pos_y=1.0, pos_z=1.0),
                          ft_cascade=dict(att=a1, rate=a1 * r2),
                          pd={q: 1.0 for q in QUANTITIES})
            continue
        # tau = 1/rate, tau = 1/wn: the exponent in the factor is minus that in tau; a
        # motor lag is the time constant tau itself
        sign = 1.0 if f == "motor_lag" else -1.0
        out[f] = dict(ft={q: sign * v for q, v in per_tau.items()},
                      ft_cascade=dict(pos_x=sign * cascade, pos_y=sign * cascade),
                      pd=None)
    notes = dict(
        delay="two values, 0 and 1 sample (h = 1/rate): no power law to fit or predict; as a "
              "time scale a one-sample delay is the period h itself, whose law is the rate "
              "factor's (the bounds' ratio delay 1 / delay 0 is reported instead)",
        omega_d="a choice of how Omega_d is obtained, not a size: no power law",
        noise_pos="FT attitude and rate: no law of the attitude loop alone (the noise does not "
                  "enter it); the cascade entries follow the tilt command's eps^alpha_1")
    return dict(exponents=out, weights=dict(position=[w_e, w_de], attitude=[1.0, r2]),
                degrees=dict(position=kp, attitude=ka), notes=notes)


def fly_constructed(spec, draws):
    """Fly constructed ``draws`` (N,) of the campaign ``spec`` in this process, through the
    campaign's own path (:func:`quadsym.campaign.batches.tasks` on a one-worker
    :class:`~quadsym.campaign.backends.LocalBackend`), and return the final accumulators
    ``{controller: (acc (N, NACC), errors (N,))}`` (:data:`quadsym.campaign.vectors.ACC_NAMES`):
    the window metrics ``res_att`` and ``res_rate`` are there, not in the campaign's table.

    Parameters
    ----------
    spec : quadsym.campaign.CampaignSpec
        The campaign.
    draws : dict
        Draw columns, each (N,) (units of :mod:`quadsym.campaign.sampling`).

    Returns
    -------
    dict
        ``{controller: (acc (N, NACC), errors (N,))}``.
    """
    from quadsym.campaign import vectors
    from quadsym.campaign.backends import LocalBackend
    from quadsym.campaign.batches import tasks
    out = {c: (np.full((spec.n, vectors.NACC), np.nan), np.full(spec.n, "", dtype=object))
           for c in spec.controllers}

    def on_done(key, res):
        start, end = key
        for c, (acc, err) in zip(spec.controllers, res[1]):
            out[c][0][start:end] = acc
            out[c][1][start:end] = err or ""
    LocalBackend(1).map(spec, tasks(spec, draws), on_done, draws)
    return out


def window_bounds(acc, errors=None):
    """The quantities of :data:`QUANTITIES` from campaign accumulators ``acc`` (N, NACC):
    ``res_x .. res_z``, ``res_att``, ``res_rate`` (None for a run that was frozen or
    raised: its window was not flown).

    Parameters
    ----------
    acc : array_like
        Final campaign accumulators (N, NACC).
    errors : array_like or None
        Error message per run ("" when none); None means no errors.

    Returns
    -------
    dict
        ``{quantity: [bound or None, ...]}`` (m, dimensionless, rad/s as in :data:`QUANTITIES`).
    """
    from quadsym.campaign import vectors
    I = vectors.acc_index
    acc = np.asarray(acc, float)
    errors = np.full(acc.shape[0], "", dtype=object) if errors is None else np.asarray(errors)
    ok = np.isfinite(acc[:, I("stop"):]).all(axis=1) & (acc[:, I("stop")] == 0) & (errors == "")
    col = dict(pos_x="res_x", pos_y="res_y", pos_z="res_z", att="res_att", rate="res_rate")
    out = {q: [float(v) if k else None for v, k in zip(acc[:, I(col[q])], ok)] for q in QUANTITIES}
    return out


def _campaign_nominal(params):
    """CampaignSpec keywords that fly ``params`` (vehicle, gains, rate, Omega_d, law);
    ValueError if ``params`` sets what a campaign does not carry (other config or scenario)."""
    params = Params() if params is None else params
    default = Params()
    carried = ("rate_hz", "omega_d", "attitude_law")
    config = replace(params.config, **{k: getattr(default.config, k) for k in carried})
    if config != default.config or params.scenario != default.scenario:
        raise ParameterError("params: the fault factors fly the campaign's fault loop, which takes "
                         "the vehicle, the gains, the rate, the Omega_d mode and the attitude "
                         "law from params; its other [config] and [scenario] values must be "
                         "the defaults")
    return dict(vehicle=params.vehicle, gains=params.gains, rate_hz=params.config.rate_hz,
                omega_d=params.config.omega_d, attitude_law=params.config.attitude_law)


def fault_spec(factor, controllers=CONTROLLERS, disturbance=NO_DISTURBANCE, seed=SEED, values=None,
               params=None):
    """``(spec, draws)``: one campaign of N = len(values) constructed draws, everything
    nominal but the factor's column (all other fault columns 0), over ``DURATION_S`` s
    with the residual window ``[T_WINDOW_S, DURATION_S)``.

    Parameters
    ----------
    factor : str
        One of :data:`FAULT_FACTORS`.
    controllers : sequence of str
        Controllers to fly.
    disturbance : str
        Disturbance of the scenario (e.g. "none", "accel").
    seed : int
        Campaign seed (sensor-noise sequence).
    values : array_like or None
        Factor values (unit of the factor: s, samples or m), finite and >= 0; None uses
        the factor's own.
    params : quadsym.Params, optional
        The vehicle, gains, rate, Omega_d mode and attitude law to fly (default the
        paper's); its other config and scenario values must be the defaults.  The motor
        lag factor's values replace the vehicle's ``motor_tau``; the other factors fly it.

    Returns
    -------
    tuple
        (spec : CampaignSpec, draws : dict of (N,) arrays).

    Raises
    ------
    ValueError
        If the factor is unknown or the values are invalid.
    """
    from quadsym.campaign.sampling import sample_draws
    from quadsym.campaign.spec import CampaignSpec, Criteria
    if factor not in FAULT_FACTORS:
        raise ParameterError(f"factor = {factor!r} must be one of {tuple(FAULT_FACTORS)}")
    spec_f = FAULT_FACTORS[factor]
    values = np.array(spec_f["values"] if values is None else values, float).reshape(-1)
    if values.size == 0 or not np.all(np.isfinite(values) & (values >= 0)):
        raise ParameterError(f"values = {values.tolist()!r} for {factor} must be finite numbers >= 0 "
                         "(at least one)")
    if factor == "delay" and not np.all(np.isin(values, (0.0, 1.0))):
        raise ParameterError(f"values = {values.tolist()!r} for delay must be 0 or 1 (samples)")
    knob_max = float(values.max()) if spec_f["knob"] != "delay" else 1.0
    fly = {} if params is None else _campaign_nominal(params)
    spec = CampaignSpec(n=values.size, seed=seed, duration=DURATION_S, disturbance=disturbance,
                        knobs={spec_f["knob"]: knob_max}, controllers=tuple(controllers),
                        criteria=Criteria(window=DURATION_S - T_WINDOW_S), **fly)
    nominal = CampaignSpec(n=1, seed=seed, duration=DURATION_S, disturbance=disturbance,
                           knobs={spec_f["knob"]: knob_max}, **fly)
    draws = {k: np.repeat(np.asarray(v, float), values.size)
             for k, v in sample_draws(nominal).items()}
    for k in ("tau_m", "delay", "noise_pos", "noise_vel", "noise_att", "noise_rate"):
        draws[k] = np.zeros(values.size)      # only the factor's own column is non-zero
    draws["tau_m"][:] = spec.params().vehicle.motor_tau     # the vehicle's own lag (0: none)
    draws[spec_f["column"]] = values
    return spec, draws


def fault_bounds(factor, controllers=CONTROLLERS, disturbance=NO_DISTURBANCE, seed=SEED, values=None,
                 params=None):
    """Bounds against a plant-side fault factor, through the campaign's fault loop.

    One campaign of constructed draws (:func:`fault_spec`), flown by every controller;
    returns ``{controller: {quantity: [...]}}`` with every quantity of :data:`QUANTITIES`
    over the last ``DURATION_S - T_WINDOW_S`` s (the loop's window metrics res_x .. res_z,
    res_att, res_rate; :func:`window_bounds`), and None for the flight costs of
    :func:`flight_cost`: the loop's peak tilt covers the whole run (so it is the initial
    attitude's 42 deg for every value) and it counts samples with a clipped rotor, not
    rotor-samples.
    ``seed`` sets the sensor-noise sequence; ``values`` overrides the factor's values.

    Parameters
    ----------
    factor : str
        One of :data:`FAULT_FACTORS`.
    controllers : sequence of str
        Controllers to fly.
    disturbance : str
        Disturbance of the scenario (e.g. "none", "accel").
    seed : int
        Campaign seed (sensor-noise sequence).
    values : array_like or None
        Factor values (unit of the factor: s, samples or m); None uses the factor's own.
    params : quadsym.Params, optional
        What to fly (:func:`fault_spec`); default the paper's.

    Returns
    -------
    dict
        ``{controller: {quantity: [...]}}``.
    """
    spec, draws = fault_spec(factor, controllers, disturbance, seed, values, params)
    out = {}
    for c, (acc, errors) in fly_constructed(spec, draws).items():
        out[c] = window_bounds(acc, errors)
        out[c]["peak_tilt_deg"] = [None] * spec.n
        out[c]["clipped_samples"] = [None] * spec.n
    return out


def measure(params=None, factors=tuple(FACTORS), controllers=CONTROLLERS,
            disturbances=(NO_DISTURBANCE, "accel"), progress=None):
    """Fly every (factor value, controller, disturbance) and return the ``factors`` list of
    precision.json (see :mod:`quadsym_analysis.precision_report`).

    Parameters
    ----------
    params : quadsym.Params or None
        Vehicle, gains and configuration (default ``Params()``; with a fault factor, only
        the vehicle, gains, rate, Omega_d mode and attitude law may differ from it).
    factors : sequence of str
        Factors from :data:`FACTORS`.
    controllers : sequence of str
        Controllers to fly.
    disturbances : sequence of str
        Disturbances to fly (e.g. "none", "accel").
    progress : callable or None
        Receives a progress line (str) per run.

    Returns
    -------
    list of dict
        One entry per (factor, disturbance): values, bounds, fits, local exponents and the
        predicted exponents.

    Raises
    ------
    ValueError
        If a factor is unknown, or a fault factor is asked with ``params`` that set what the
        campaign's fault loop does not carry.
    """
    from quadsym.simulation import prebuild, simulate
    params = Params() if params is None else params
    if any(f in FAULT_FACTORS for f in factors):
        _campaign_nominal(params)      # what the fault loop can fly, checked before any run
    unknown = [f for f in factors if f not in FACTORS]
    if unknown:
        raise ParameterError(f"factors = {unknown!r} must be among {tuple(FACTORS)}")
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
                bounds.setdefault(f, {})[d] = fault_bounds(f, controllers, d,
                                                           params=None if params == Params() else params)
    homog = predicted_exponents(params.gains)
    pred = homog["exponents"]
    out = []
    for f in factors:
        spec = FACTORS[f]
        for d in disturbances:
            b = bounds[f][d]
            entry = dict(factor=f, unit=spec["unit"], kind=spec["kind"], disturbance=d,
                         values=list(spec["values"]), bounds=b, fit={},
                         predicted_exponent={})
            if spec["kind"] == "categorical":
                entry["fit"] = {c: {q: dict(exponent=None, r2=None) for q in QUANTITIES}
                                for c in controllers}
                entry["predicted_exponent"] = dict(ft=None, ft_cascade=None, pd=None)
                entry["relative_to_first"] = {c: {q: _ratios(b[c][q]) for q in QUANTITIES}
                                              for c in controllers}
                entry["note"] = homog["notes"][f]
                out.append(entry)
                continue
            x = np.array(spec["values"], float)
            entry["local_exponent"] = {}
            if spec.get("regime"):
                lo, hi = spec["regime"]
                sel = (x >= lo * (1 - 1e-12)) & (x <= hi * (1 + 1e-12))
                entry["regime"] = [lo, hi]
                entry["fit_regime"] = {}
            for c in controllers:
                entry["fit"][c], entry["local_exponent"][c] = {}, {}
                for q in QUANTITIES:
                    p, r2 = fit_power_law(x, b[c][q])
                    entry["fit"][c][q] = dict(exponent=p, r2=r2)
                    entry["local_exponent"][c][q] = local_exponents(x, b[c][q])
                    if spec.get("regime"):
                        p, r2 = fit_power_law(x[sel], [b[c][q][i] for i in np.nonzero(sel)[0]])
                        entry["fit_regime"].setdefault(c, {})[q] = dict(exponent=p, r2=r2)
            entry["predicted_exponent"] = {
                "ft": pred[f]["ft"] if d == "none" else None,
                "ft_cascade": pred[f]["ft_cascade"] if d == "none" else None,
                "pd": pred[f]["pd"] if d == "none" else {q: 0.0 for q in QUANTITIES}}
            if f in homog["notes"]:
                entry["note"] = homog["notes"][f]
            out.append(entry)
    return out


def _ratios(v):
    """``v[i] / v[0]`` (None where either is None or v[0] is 0)."""
    return [None if (a is None or v[0] is None or v[0] == 0) else float(a / v[0]) for a in v]


def local_exponents(x, y, floor=1e-14):
    """Slopes of log y against log x between consecutive values (None where a bound is
    missing or below ``floor``): where a factor dominates they settle at its exponent.

    Parameters
    ----------
    x : sequence of float
        Factor values (unit of the factor).
    y : sequence of float or None
        Bounds at those values (unit of the quantity).
    floor : float
        Bounds at or below it give None (unit of the quantity).

    Returns
    -------
    list of float or None
        len(x) - 1 slopes.
    """
    out = []
    for i in range(len(x) - 1):
        a, b = y[i], y[i + 1]
        ok = a is not None and b is not None and a > floor and b > floor
        out.append(float(np.log(b / a) / np.log(x[i + 1] / x[i])) if ok else None)
    return out
