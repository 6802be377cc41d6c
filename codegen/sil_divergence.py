"""Why the SIL's rotor speeds differ by ~2e-2 rad/s while its positions agree to 4e-11 m.

A measurement of a :class:`quadsym_codegen.sil.SilResult` (the software-in-the-loop
comparison of docs/c_export.md):

1. the C controller is not the cause: the Python reference evaluated on the very states
   the C controller saw (``vectors.reference_run``, memory carried) gives the C rotor
   speeds exactly (``c_vs_python_same_states`` = 0);
2. the two loops' *states* differ (the plant is evaluated fused with the controller in
   ``simulate`` and alone in the SIL: last-bit differences), and much more in attitude
   and body rate than in position (``dp``, ``dq``, ``dOmega``);
3. the rotor-speed difference, mapped through the mixer (10), is almost only a yaw
   torque (``channels_worst`` = ``|M (w_C^2 - w_py^2)| = [dT, dtau1, dtau2, dtau3]`` at the
   worst sample, ``channels`` its maximum over the run): yaw moves the position only
   through the attitude, hence positions agree;
4. at the worst sample the yaw component xi_3 of the inner term of (32),
   xi = sig^(1/r_2)(Omega_e) + beta_1^(1/r_2) e_v, is ~1e-8 and changes sign from
   sample to sample (the discrete-time finite-time law chatters at zero), where the
   slope ``r_3 |xi|^(r_3 - 1)`` of sig^(r_3) is ~1e4: a 3e-8 difference of xi_3 becomes
   ``beta_2 J_zz |d sig^(r_3)(xi_3)| ~ 4e-5`` N m of yaw torque, i.e. 4e-5 / (4 kappa) =
   8.7 (rad/s)^2 of w^2 and 8.7 / (2 w) = 0.023 rad/s at w = 190 rad/s;
5. the PD baseline (r_2 = r_3 = 1: Lipschitz) in the same comparison differs by ~1e-11
   rad/s (``python -m quadsym_codegen.sil_divergence`` prints both).

:func:`divergence` returns these figures; :func:`main` prints them.
"""
import sys
from dataclasses import replace

import casadi as ca
import numpy as np

import quadsym
from quadsym import layout
from quadsym.attitude_control import angular_velocity_error, attitude_xi
from quadsym.model import mixer_matrix
from quadsym.params import CONTROLLERS, DEFAULT_CONTROLLER, Params
from quadsym.theta import CONTROLLER_THETA_NAMES
from quadsym.powers import sig

from .vectors import reference_run


def _xi_function(r_2, beta_1):
    """xi(e, Omega, Omega_d) of eq. (32) (the argument of sig^(r_3))."""
    e, om, om_d = ca.SX.sym("e", 4), ca.SX.sym("Omega", 3), ca.SX.sym("Omega_d", 3)
    xi = attitude_xi(angular_velocity_error(e, om, om_d), e[1:4], sig(beta_1, 1.0 / r_2), r_2)
    return ca.Function("xi", [e, om, om_d], [xi])


def _aux(A, names):
    return A[:, [layout.aux_index(n) for n in names]]


def divergence(res, controller=DEFAULT_CONTROLLER, omega_d=None, params=None):
    """Figures 1-4 of the module doc for ``res = sil(controller, omega_d, params=params)``.

    Parameters
    ----------
    res : quadsym_codegen.sil.SilResult
        A double-precision SIL run (at least two samples: the rate is read from ``t``).
    controller : "ft" or "pd"
        The controller ``res`` was flown with.
    omega_d : str, optional
        Its Omega_d mode (default ``params.config.omega_d``).
    params : quadsym.Params, optional
        Its parameters (the paper's section 4 if omitted).

    Returns
    -------
    dict
        ``c_vs_python_same_states`` and ``dw_max`` (rad/s), ``t_worst`` (s), ``w_worst``
        (rad/s), the state differences ``dp`` (m), ``dq`` (quaternion, dimensionless) and
        ``dOmega`` (rad/s), ``channels`` / ``channels_worst`` ([dT in N, dtau1..3 in N m],
        over the run / at ``t_worst``), ``xi_c`` and ``xi_python`` (xi of (32) at
        ``t_worst``), ``slope`` (``r_3 |xi|^(r_3 - 1)``), ``dtau3_predicted`` (N m),
        ``chatter_dw`` (rad/s, within +-50 ms of ``t_worst``) and ``xi3_sign_changes``.
    """
    params = Params() if params is None else params
    omega_d = params.config.omega_d if omega_d is None else omega_d
    rate = 1.0 / (res.t[1] - res.t[0])
    py = quadsym.Controller(controller, omega_d=omega_d, params=replace(
        params, config=replace(params.config, rate_hz=rate)))
    R = res.reference.ref
    W_same, _, A_c = reference_run(py.function, res.x, R, py.theta)
    x_ref = np.column_stack([res.reference.p, res.reference.v, res.reference.q,
                             res.reference.omega])
    _, _, A_r = reference_run(py.function, x_ref, R, py.theta)
    th = dict(zip(CONTROLLER_THETA_NAMES, py.theta))
    M = np.array(mixer_matrix(th["b"], th["kappa"], th["d"], (th["arm_cos"], th["arm_sin"])))
    dw = np.max(np.abs(res.w - res.reference.w), axis=1)
    k = int(np.argmax(dw))
    channels = np.max(np.abs((res.w ** 2 - res.reference.w ** 2) @ M.T), axis=0)
    _, _, r_2, r_3 = py.gains.exponents()
    xi = _xi_function(r_2, th["beta_1"])
    e_names, wd_names = ("e0", "e1", "e2", "e3"), ("Wd1", "Wd2", "Wd3")
    xi_c = np.array(xi(_aux(A_c, e_names)[k], res.x[k, layout.OMEGA], _aux(A_c, wd_names)[k])).ravel()
    xi_r = np.array(xi(_aux(A_r, e_names)[k], x_ref[k, layout.OMEGA], _aux(A_r, wd_names)[k])).ravel()
    win = np.abs(res.t - res.t[k]) <= 0.05
    return {
        "c_vs_python_same_states": float(np.max(np.abs(res.w - W_same))),
        "dw_max": float(dw[k]), "t_worst": float(res.t[k]),
        "w_worst": float(res.w[k, np.argmax(np.abs(res.w[k] - res.reference.w[k]))]),
        "dp": float(np.max(np.abs(res.x[:, layout.P] - res.reference.p))),
        "dq": float(np.max(np.abs(res.x[:, layout.Q] - res.reference.q))),
        "dOmega": float(np.max(np.abs(res.x[:, layout.OMEGA] - res.reference.omega))),
        "channels": channels,                                # [dT N, dtau1..3 N m], max over the run
        "channels_worst": np.abs(M @ (res.w[k] ** 2 - res.reference.w[k] ** 2)),   # at t_worst
        "xi_c": xi_c, "xi_python": xi_r,
        "slope": r_3 * np.abs(xi_c) ** (r_3 - 1.0),
        "dtau3_predicted": float(th["beta_2"] * th["Jzz"] * abs(
            np.sign(xi_c[2]) * abs(xi_c[2]) ** r_3 - np.sign(xi_r[2]) * abs(xi_r[2]) ** r_3)),
        "chatter_dw": float(np.max(np.abs(np.diff(res.w[win], axis=0)))),   # one run, +-50 ms
        "xi3_sign_changes": int(np.sum(np.diff(np.sign(
            xi(_aux(A_c, e_names)[win].T, res.x[win][:, layout.OMEGA].T,
               _aux(A_c, wd_names)[win].T)[2, :].full().ravel())) != 0)),
    }


def main(argv=None):
    """Print :func:`divergence` for FT and PD (``python -m quadsym_codegen.sil_divergence [DURATION]``).

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default ``sys.argv[1:]``): ``[DURATION]``, the flight
        duration of each SIL run (s); an empty list flies 40 s.

    Returns
    -------
    int
        Exit code 0.
    """
    from .sil import sil
    duration = float((sys.argv[1:] if argv is None else argv or ["40"])[0])
    for controller in CONTROLLERS:
        res = sil(controller=controller, precision="double", duration=duration)
        d = divergence(res, controller)
        print(f"{controller}: max |w_C - w_python| = {d['dw_max']:.3g} rad/s at t = {d['t_worst']:.3f} s "
              f"(w = {d['w_worst']:.1f}); C vs Python on the same states: {d['c_vs_python_same_states']:.3g}")
        print(f"    state differences: |dp| {d['dp']:.3g} m, |dq| {d['dq']:.3g}, |dOmega| {d['dOmega']:.3g} rad/s")
        print("    through the mixer, max |dT|, |dtau1|, |dtau2|, |dtau3| = "
              + ", ".join(f"{v:.3g}" for v in d["channels"]))
        print(f"    worst sample: xi_C = {np.array2string(d['xi_c'], precision=3)}, xi_python = "
              f"{np.array2string(d['xi_python'], precision=3)}, slope r_3|xi|^(r_3-1) = "
              f"{np.array2string(d['slope'], precision=3)}; beta_2 Jzz |d sig^r_3(xi_3)| = "
              f"{d['dtau3_predicted']:.3g} N m")
        print(f"    within one run (+-50 ms): max sample-to-sample |dw| {d['chatter_dw']:.3g} rad/s, "
              f"xi_3 sign changes {d['xi3_sign_changes']} in 100 samples")
    return 0


if __name__ == "__main__":
    sys.exit(main())
