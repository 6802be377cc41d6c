"""Theorem 2's Lyapunov argument for the hybrid attitude law (quadsym.attitude_law).

The hybrid law feeds (32) with e~ = h e, where e is the error (29) of the measured
(path-lifted) quaternion and h in {-1, +1} is the hysteretic sign with flow set
F = {h e0 >= -delta} and jump set D = {h e0 <= -delta} (jump h -> -h).  Since E(e) of
(31) is linear in e and C of (30) is quadratic, e~ obeys (30) exactly as e does, and the
torque is (32) of e~: on F the closed loop in e~ *is* the paper's.  Hence, eq. by eq.:

* (34)  V1 = (e~0 - 1)^2 + e~_v.e~_v = 2 - 2 h e0  (= ``2 - 2|e0|`` outside the band
  ``|e0| < delta``; up to 2 + 2 delta inside it).
* (35)-(48), (50): unchanged with e -> e~ (same field, same V2 integrand); checked here on
  F through the code's own :func:`quadsym.attitude_law.attitude_error`, in the raw
  coordinates (e, Omega_e) with h a parameter.
* (49): the paper needs e0 >= 0 "after a finite t*" (the unstable e0 = -1).  On F,
  ``V1 = 2 (1 - e~0) = 2 |e~_v|^2 / (1 + e~0) <= 2/(1 - delta) |e~_v|^2`` with no t*:
  (49') V1 <= 2/(1 - delta) sum e~_j^2.
* (51'), (52'): rho_delta = max{2/(1 - delta), 2^(1 - r_2)} = 2/(1 - delta) replaces rho = 2;
  (52') holds (where it holds) on all of F, not only on the hemisphere e0 >= 0.
* Jumps (new): on D, e~ -> -e~ with V1 from 2 + 2 delta to 2 - 2 delta (Delta V1 = -4 delta,
  the reason for the hysteresis, Mayhew, Sanfelice & Teel, IEEE TAC 2011); but the lower
  limit f* = -beta_1 sig^(r_2)(e~_v) of (39) changes sign, so Delta V2 = -4 delta +
  sum_j [W(Omega_e,j, -f*_j) - W(Omega_e,j, f*_j)] can be > 0: V2 is *not* shown to decrease
  across jumps.  :func:`jump_changes` measures where.  Lemma 2 then applies on each flow
  interval, from the last jump on (:func:`lemma2_hybrid`).

``python -m quadsym_analysis.attitude_law_lyapunov --out-dir DIR`` writes the JSON/markdown
report; :func:`run_attitude_law_lyapunov` is the hook for ``quadsym lyapunov``.
"""
import argparse
import json
import os
from dataclasses import replace
from functools import lru_cache

import casadi as ca
import numpy as np

from quadsym.attitude_control import attitude_control, error_dynamics
from quadsym.attitude_law import attitude_error
from quadsym.defaults import SEED
from quadsym.metrics import settled_from
from quadsym.params import ControllerConfig, Gains, Params, Scenario, Vehicle
from quadsym.powers import sig
from quadsym.quaternion import error_rotation
from quadsym.report import md_table

from . import attitude_lyapunov as al
from . import lyapunov_checks as lc
from .settings import LyapunovSettings

#: Parameters of the hybrid checks: those of attitude_lyapunov, then the sign h.
PARAM_NAMES = al.PARAM_NAMES + ("h",)
CHECK_NAMES = ("eq37", "eq48", "eq49", "eq51", "eq52")
OUTPUT_NAMES = ("V1", "V2", "dV1", "dV2", "e_used0") + CHECK_NAMES
DELTA = ControllerConfig.hysteresis_band
IDENTITY = ca.DM([1.0, 0.0, 0.0, 0.0])


def rho_delta(r, delta):
    """rho of (51') for the hybrid law: max{2/(1 - delta), 2^(1 - r_2)} (dimensionless).

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).

    Returns
    -------
    float
        rho_delta of (51') (dimensionless).

    Raises
    ------
    ValueError
        If delta is not in (0, 1).
    """
    r2, _ = al.exponents(r)
    if not 0.0 < delta < 1.0:
        raise ValueError(f"delta = {delta!r} must be in (0, 1)")
    return max(2.0 / (1.0 - delta), 2.0 ** (1.0 - r2))


def used_error(e, h, delta):
    """The error the hybrid law feeds (32) at raw error ``e`` with sign memory ``h``.

    Through :func:`quadsym.attitude_law.attitude_error` with q_track = identity (so the
    measured quaternion is e) and the previous memory zeta = h e (a consistent state):
    h e on F, -h e on D.

    Parameters
    ----------
    e : casadi.SX
        Raw error quaternion (29), 4-vector.
    h : casadi.SX or float
        Sign memory h in {-1, +1}.
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).

    Returns
    -------
    casadi.SX
        The error e~ fed to (32), 4-vector.
    """
    e_used, _ = attitude_error("hybrid", IDENTITY, e, h * e, delta)
    return e_used


def check_expressions(X, P, r, delta, J=None):
    """V1, V2, their AD derivatives along the hybrid closed loop and the residuals.

    ``X`` = (e (raw), Omega_e), ``P`` = PARAM_NAMES.  A residual <= 0 holds:
    eq37, eq48 as in :func:`quadsym_analysis.attitude_lyapunov.check_expressions` with e~;
    ``eq49`` = V1 - 2/(1 - delta) e~_v.e~_v; ``eq51`` = V2 - rho_delta (e~_v.e~_v + xi.xi);
    ``eq52`` = dV2/dt + rho_delta^(-k) V2^k, k = (1 + r_2)/2.  Meaningful on F only.

    Parameters
    ----------
    X : casadi.SX
        State (e (4), Omega_e (3)): raw error quaternion and angular-velocity error (rad/s).
    P : casadi.SX
        Parameters :data:`PARAM_NAMES`: beta_1, beta_2 (1/s for r = 0), Omega_d (rad/s),
        dOmega_d (rad/s^2), h.
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).
    J : array_like or None
        Inertia matrix (3, 3) (kg m^2); None uses the default vehicle's.

    Returns
    -------
    dict
        CasADi expressions ``V1``, ``V2``, ``dV1``, ``dV2``, ``e_used0`` and the residuals
        ``eq37``, ``eq48``, ``eq49``, ``eq51``, ``eq52``.
    """
    r2, r3 = al.exponents(r)
    J = ca.DM(Vehicle().J_matrix if J is None else J)
    e, We = X[0:4], X[4:7]
    b1, b2, Wd, dWd, h = P[0], P[1], P[2:5], P[5:8], P[8]
    et = used_error(e, h, delta)
    Omega = We + error_rotation(e) @ Wd
    tau = attitude_control(et, Omega, Wd, dWd, J, b1, b2, r2, r3)
    de, dWe = error_dynamics(e, We, Wd, dWd, J, tau)
    F = ca.vertcat(de, dWe)
    Xt = ca.vertcat(h * e, We)                    # e~ of the flow set, as a function of X
    V1 = al.v1_expression(Xt)
    evt = Xt[1:4]
    f_star = -b1 * sig(evt, r2)
    FS = ca.SX.sym("f_star", 3)                   # held fixed under AD (al.v2_expression)
    V2s = al.v2_expression(Xt, P, r, FS)
    dV1 = ca.jtimes(V1, X, F)
    V2, dV2 = ca.substitute([V2s, ca.jtimes(V2s, X, F)], [FS], [f_star])
    xi = al.xi_expression(Xt, P, r)
    pe = ca.sum1(ca.fabs(evt) ** (1.0 + r2))
    px = ca.sum1(ca.fabs(xi) ** (1.0 + r2))
    rh, k = rho_delta(r, delta), (1.0 + r2) / 2.0
    return dict(
        V1=V1, V2=V2, dV1=dV1, dV2=dV2, e_used0=et[0],
        eq37=dV1 + b1 * pe - ca.dot(evt, We - f_star),
        eq48=dV2 + pe + px,
        eq49=V1 - 2.0 / (1.0 - delta) * ca.dot(evt, evt),
        eq51=V2 - rh * (ca.dot(evt, evt) + ca.dot(xi, xi)),
        eq52=dV2 + rh ** (-k) * ca.fmax(V2, 0.0) ** k,
    )


@lru_cache(maxsize=None)
def check_function(r, delta=DELTA):
    """``hybrid_checks(X[7], P[9]) -> (V1, V2, dV1, dV2, e_used0, eq37, eq48, eq49, eq51, eq52)``.

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).

    Returns
    -------
    casadi.Function
        ``hybrid_attitude_checks`` with inputs ``X`` (7), ``P`` (9) and the outputs
        :data:`OUTPUT_NAMES`.
    """
    X, P = ca.SX.sym("X", 7), ca.SX.sym("P", len(PARAM_NAMES))
    ex = check_expressions(X, P, r, float(delta))
    return ca.Function("hybrid_attitude_checks", [X, P], ca.cse([ex[k] for k in OUTPUT_NAMES]),
                       ["X", "P"], list(OUTPUT_NAMES))


def sample_flow_set(n, rng, delta, omega_box=LyapunovSettings.omega_box, h=1.0):
    """(n, 7) states (e, Omega_e) with e uniform on S^3 restricted to h e0 > -delta
    (strictly inside F, where the law is smooth), Omega_e uniform in the box (rad/s).

    Parameters
    ----------
    n : int
        Number of states.
    rng : numpy.random.Generator
        Random generator.
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).
    omega_box : float
        Half-width of the box of Omega_e (rad/s).
    h : float
        Sign memory h in {-1, +1} defining F.

    Returns
    -------
    numpy.ndarray
        (n, 7) states (e, Omega_e).
    """
    out = np.empty((0, 7))
    while out.shape[0] < n:
        X = lc.sample_attitude(2 * n, rng, omega_box)
        out = np.vstack([out, X[h * X[:, 0] > -delta]])
    return out[:n]


def jump_changes(n, rng, beta_1, r, delta, omega_box=LyapunovSettings.omega_box):
    """Delta V1 and Delta V2 (closed form of (39)) at n states of the jump boundary
    e~0 = -delta (e~_v uniform on its sphere, Omega_e in the box): e~ -> -e~.

    Parameters
    ----------
    n : int
        Number of states on the jump boundary.
    rng : numpy.random.Generator
        Random generator.
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).
    omega_box : float
        Half-width of the box of Omega_e (rad/s).

    Returns
    -------
    dict
        ``points``, ``delta_V1``, ``delta_V2_max``, ``delta_V2_min``,
        ``fraction_V2_increases``, ``omega_box_rad_s``.
    """
    ev = rng.standard_normal((n, 3))
    ev *= np.sqrt(1.0 - delta ** 2) / np.linalg.norm(ev, axis=1, keepdims=True)
    before = np.column_stack([np.full(n, -delta), ev, rng.uniform(-omega_box, omega_box, (n, 3))])
    after = np.column_stack([-before[:, 0:4], before[:, 4:7]])
    V1b, V1a = 2 - 2 * before[:, 0], 2 - 2 * after[:, 0]
    V2b, V2a = al.v2_numpy(before, beta_1, r), al.v2_numpy(after, beta_1, r)
    d2 = V2a - V2b
    return dict(points=n, delta_V1=float(np.mean(V1a - V1b)),
                delta_V2_max=float(d2.max()), delta_V2_min=float(d2.min()),
                fraction_V2_increases=float(np.mean(d2 > 0)),
                omega_box_rad_s=omega_box)


def lemma2_hybrid(label, q0, law, beta_1=Gains.beta_1, beta_2=Gains.beta_2, r=Gains.r,
                  duration=LyapunovSettings.lemma2_duration, threshold=LyapunovSettings.settle_threshold,
                  rate_hz=ControllerConfig.rate_hz, delta=DELTA,
                  omega0=Scenario.omega0):
    """Lemma 2's bound vs the settling time of V2 along a simulated flight (section 4's
    references) from attitude ``q0`` and body rate ``omega0`` (rad/s), for ``law`` ("paper": c = rho^(-a) with rho = 2 of
    (51); "hybrid": rho_delta, and the bound counted from the last jump of h).

    Parameters
    ----------
    label : str
        Name of the start.
    q0 : array_like
        Initial attitude quaternion.
    law : {"paper", "hybrid"}
        Attitude law flown.
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    duration : float
        Length of the simulation (s).
    threshold : float
        V2 level below which the run counts as settled (dimensionless).
    rate_hz : float
        Controller rate (Hz).
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).
    omega0 : array_like
        Initial body rate (rad/s).

    Returns
    -------
    dict
        rho, c, alpha of (52), the number of jumps, ``bound_s`` and ``settling_time_s``
        (s), ``within_bound`` and the e0 figures.
    """
    from quadsym.simulation import simulate
    g = replace(Params().gains, beta_1=beta_1, beta_2=beta_2, r=r)
    p = Params(gains=g, config=ControllerConfig(rate_hz=rate_hz, attitude_law=law,
                                                hysteresis_band=delta),
               scenario=Scenario(q0=tuple(q0), omega0=tuple(omega0)))
    tr = simulate("ft", duration=duration, rate_hz=rate_hz, params=p)
    Xa, _ = lc.trajectory_states(tr)       # e = the error the controller used (e~)
    V2 = al.v2_numpy(Xa, beta_1, r)
    r2, _ = al.exponents(r)
    a = (1 + r2) / 2
    rho = al.rho(r) if law == "paper" else rho_delta(r, delta)
    c = rho ** (-a)
    e0 = Xa[:, 0]
    # a jump of h makes the used e0 leap from about -delta to +delta (flows move it by
    # ~1e-3 a sample); the paper's law has no jumps
    jumps = list(np.nonzero(np.abs(np.diff(e0)) > delta)[0] + 1) if law == "hybrid" else []
    k0 = jumps[-1] if jumps else 0
    bound = tr.t[k0] + V2[k0] ** (1 - a) / (c * (1 - a))
    ts = settled_from(tr.t, V2 > threshold)
    return dict(label=label, law=law, q0=[float(v) for v in q0], omega0=list(map(float, omega0)),
                e0_initial=float(e0[0]),
                rho=rho, c=c, alpha=a, jumps=len(jumps),
                last_jump_s=float(tr.t[k0]) if jumps else None, V2_from=float(V2[k0]),
                bound_s=float(bound), settling_time_s=ts,
                within_bound=bool(ts is not None and ts <= bound),
                e0_min_used=float(e0.min()), duration_s=duration)


#: (label, q0, omega0 rad/s) of the Lemma 2 comparison: section 4's start, two far ones,
#: and one spinning away from the set-point (the hybrid law's h jumps once on it).
LEMMA2_STARTS = (
    ("section 4 q0", (0.8832, 0.3, -0.2, -0.3), (0.0, 0.0, 0.0)),
    ("150 deg about x", (np.cos(np.radians(75)), np.sin(np.radians(75)), 0.0, 0.0), (0.0, 0.0, 0.0)),
    ("e0 < 0: 200 deg about y", (np.cos(np.radians(100)), 0.0, np.sin(np.radians(100)), 0.0),
     (0.0, 0.0, 0.0)),
    ("150 deg about x, spinning away at 10 rad/s",
     (np.cos(np.radians(75)), np.sin(np.radians(75)), 0.0, 0.0), (10.0, 0.0, 0.0)),
)


def run_attitude_law_lyapunov(out_dir=None, samples=100_000, seed=SEED, omega_box=LyapunovSettings.omega_box,
                              beta_1=Gains.beta_1, beta_2=Gains.beta_2, r=Gains.r, delta=DELTA,
                              lemma2_duration=LyapunovSettings.lemma2_duration, lemma2=True):
    """Every check of the hybrid law and the paper's for comparison; returns a dict and
    writes ``attitude_law_lyapunov.json`` / ``.md`` into ``out_dir`` if given.

    Sampled: ``samples`` states on F for h = +1 and h = -1 (the two must agree: the law is
    invariant to (e, h) -> (-e, -h)), the paper's checks on all of S^3 and on e0 >= 0,
    the jump boundary, and (``lemma2``) :data:`LEMMA2_STARTS` for both laws.

    Parameters
    ----------
    out_dir : str or None
        Directory of the JSON and Markdown reports; None writes nothing.
    samples : int
        Sampled states per set, >= 10.
    seed : int
        Seed of numpy's default_rng.
    omega_box : float
        Half-width of the box of Omega_e (rad/s).
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    delta : float
        Hysteresis band delta, in (0, 1) (dimensionless, on e0).
    lemma2_duration : float
        Length of each Lemma 2 simulation (s).
    lemma2 : bool
        Whether to run the Lemma 2 flights.

    Returns
    -------
    dict
        The report (checks, jumps, lemma2, invariance figures).

    Raises
    ------
    ValueError
        If ``samples`` < 10.
    """
    if int(samples) < 10:
        raise ValueError(f"samples = {samples!r} must be >= 10")
    rng = np.random.default_rng(seed)
    n = int(samples)
    P0 = al.params_vector(beta_1, beta_2)
    hyb = check_function(r, delta)
    res = dict(command="attitude_law_lyapunov", beta_1=beta_1, beta_2=beta_2, r=r, delta=delta,
               rho_paper=al.rho(r), rho_delta=rho_delta(r, delta), samples=n, seed=seed,
               omega_box_rad_s=omega_box, tolerance=lc.TOLERANCE, checks={})
    Xp = sample_flow_set(n, rng, delta, omega_box, 1.0)
    out_p = lc.evaluate(hyb, Xp, np.r_[P0, 1.0])
    Xm = np.column_stack([-Xp[:, 0:4], Xp[:, 4:7]])          # the same states, h = -1
    out_m = lc.evaluate(hyb, Xm, np.r_[P0, -1.0])
    res["invariance_max_abs_difference"] = float(max(
        np.max(np.abs(out_p[k] - out_m[k])) for k in OUTPUT_NAMES))
    res["e_used_on_flow_set_min"] = float(out_p["e_used0"].min())
    for name in CHECK_NAMES:
        res["checks"][f"hybrid_{name}_flow_set"] = lc.summarise(out_p[name], Xp, al.STATE_NAMES)
        band = Xp[:, 0] < 0
        res["checks"][f"hybrid_{name}_band"] = lc.summarise(out_p[name], Xp, al.STATE_NAMES, band)
    pap = al.check_function(r)
    Xs = lc.sample_attitude(n, rng, omega_box)
    out_s = lc.evaluate(pap, Xs, P0)
    for name in ("eq37", "eq48", "eq51", "eq52"):
        res["checks"][f"paper_{name}_sphere"] = lc.summarise(out_s[name], Xs, al.STATE_NAMES)
        res["checks"][f"paper_{name}_e0_nonneg"] = lc.summarise(out_s[name], Xs, al.STATE_NAMES,
                                                                Xs[:, 0] >= 0)
    res["jumps"] = jump_changes(n, rng, beta_1, r, delta, omega_box)
    res["lemma2"] = []
    if lemma2:
        for label, q0, w0 in LEMMA2_STARTS:
            for law in ("paper", "hybrid"):
                res["lemma2"].append(lemma2_hybrid(label, q0, law, beta_1, beta_2, r,
                                                   lemma2_duration, delta=delta, omega0=w0))
    if out_dir is not None:
        os.makedirs(out_dir, exist_ok=True)
        with open(os.path.join(out_dir, "attitude_law_lyapunov.json"), "w") as fh:
            json.dump(res, fh, indent=1, default=float)
        with open(os.path.join(out_dir, "attitude_law_lyapunov.md"), "w") as fh:
            fh.write(markdown(res))
    return res


def markdown(res):
    """The Markdown report of :func:`run_attitude_law_lyapunov`.

    Parameters
    ----------
    res : dict
        Result of :func:`run_attitude_law_lyapunov`.

    Returns
    -------
    str
        The report.
    """
    lines = [f"# Lyapunov checks of the hybrid attitude law (delta = {res['delta']})", "",
             f"beta_1 = {res['beta_1']}, beta_2 = {res['beta_2']}, r = {res['r']:.6g}; "
             f"{res['samples']} sampled states per set, |Omega_e| box {res['omega_box_rad_s']} rad/s; "
             f"rho = {res['rho_paper']} (paper), rho_delta = {res['rho_delta']:.6g} (hybrid).", "",
             f"Invariance (e, h) -> (-e, -h): max |difference| of every output "
             f"{res['invariance_max_abs_difference']:.3g}.", "",
             md_table(["check", "points", "holds", "worst residual"],
                      [[k, s["points"],
                        "-" if s["holds_fraction"] is None else f"{s['holds_fraction']:.6f}",
                        "-" if s["worst"] is None else f"{s['worst']['value']:.3g}"]
                       for k, s in res["checks"].items()]).rstrip("\n")]
    j = res["jumps"]
    lines += ["", f"Jumps (e~0 = -delta, {j['points']} states): Delta V1 = {j['delta_V1']:.6g}; "
              f"Delta V2 in [{j['delta_V2_min']:.3g}, {j['delta_V2_max']:.3g}], "
              f"V2 increases at {100 * j['fraction_V2_increases']:.1f}% of them.", ""]
    if res["lemma2"]:
        lines.append(md_table(
            ["start", "law", "e0(0)", "jumps", "rho", "bound (s)", "settling of V2 (s)", "within"],
            [[L["label"], L["law"], f"{L['e0_initial']:.3f}", L["jumps"], f"{L['rho']:.4g}",
              f"{L['bound_s']:.3f}",
              "-" if L["settling_time_s"] is None else f"{L['settling_time_s']:.3f}",
              L["within_bound"]] for L in res["lemma2"]]).rstrip("\n"))
    return "\n".join(lines) + "\n"


def main(argv=None):
    """Command line: run the checks and print the report (``python -m quadsym_analysis.attitude_law_lyapunov``).

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments; None reads ``sys.argv``.

    Returns
    -------
    int
        Exit status 0.
    """
    p = argparse.ArgumentParser(prog="python -m quadsym_analysis.attitude_law_lyapunov")
    p.add_argument("--out-dir", default=None)
    p.add_argument("--samples", type=int, default=100_000)
    p.add_argument("--seed", type=int, default=SEED)
    p.add_argument("--delta", type=float, default=DELTA)
    a = p.parse_args(argv)
    res = run_attitude_law_lyapunov(a.out_dir, samples=a.samples, seed=a.seed, delta=a.delta)
    print(markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
