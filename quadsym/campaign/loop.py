"""The campaign closed loop: the paper's controller on a plant with fault knobs, plus metrics.

One sample of this loop is :func:`quadsym.closed_loop.closed_loop_period` -- the closed
loop of the simulator (controller of section 3, ZOH, RK4 plant (3), (7)-(10)) -- with its
plant-side fault options fed from the per-run parameters (all off by default, so that
the paper's scenario is unchanged), the attitude law and the measured quaternion's sign
pattern of :class:`~quadsym.campaign.loop_spec.LoopSpec` (:data:`~quadsym.campaign.spec.FLIPS`).  The fault terms, as a run's parameters set them:

* **sensor noise** -- the controller sees ``x + noise`` (position, velocity, a small
  rotation ``dq = 1/2 E(q) delta`` of the quaternion, body rate); the noise is a per-step
  input (standard normal, drawn by the caller from its seeded generator) scaled by the
  per-run standard deviations ``noise_p`` (m), ``noise_v`` (m/s), ``noise_att`` (rad),
  ``noise_rate`` (rad/s);
* **one-sample delay** -- with ``delay = 1`` the rotor command computed at t_k reaches
  the motors at t_(k+1) (an actuation delay; the buffer starts at the nominal hover
  speed);
* **rotor-speed limits** -- the true motors saturate at ``[omega_min_p, omega_max_p]``
  (rad/s), which may be tighter than the controller's nominal limits in theta_c;
* **first-order motor lag** -- each rotor speed obeys d w/dt = (w_cmd - w)/tau_m; over a
  period the exact solution ``w(s) = w_cmd + (w_k - w_cmd) exp(-s/tau_m)`` is fed to the
  RK4 stages (so any tau_m > 0 is stable).  Parameters: ``lag_on`` (1 or 0),
  ``lag_a_half = exp(-h/(2 tau_m))``, ``lag_a = exp(-h/tau_m)``; the motors start at the
  nominal hover speed;
* **loss of effectiveness** of rotors -- already in the plant (eff_1..eff_4 of
  PLANT_THETA_NAMES); the true vehicle (m, J, b, kappa) and the disturbance are the plant
  parameters too.  The controller keeps the nominal theta_c.

What this module adds on top: it accumulates, at every sample t_k = k h on the *true* state, the metrics a
campaign classifies runs with (:data:`METRIC_NAMES`; ``res_att`` and ``res_rate`` are
computed from the controller's diagnostics, as ``quadsym_analysis.precision`` measures
them, and are read from the accumulator, not written to runs.csv); a run whose state turns non-finite
("numerical") or leaves the divergence bounds ("diverged") is frozen from that sample on
and its cause and time are latched.  The orders of its vectors are :mod:`quadsym.campaign.vectors`.

``batch_function(spec)`` returns the compiled ``map`` over ``spec.batch`` runs of a
``mapaccum`` over ``spec.segment`` samples: one native call advances a batch of runs by a
segment, carrying only the accumulator (no per-sample output), through
:class:`quadsym.native_function.NativeFunction`.
"""
import threading
from functools import lru_cache

import casadi as ca

from .. import layout
from ..native_function import NativeFunction, PerThread
from ..attitude_control import angular_velocity_error
from ..closed_loop import closed_loop_period
from ..controller import controller_function
from .spec import FLIPS
from ..theta import CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES, Theta
from ..horizon import COMPILE_FLAGS
from .vectors import CRITERIA_NAMES, METRIC_NAMES, NACC, NNOISE, NRUN, RUN_PARAM_NAMES, _I

#: ``|value|`` above this counts as non-finite (an overflowing run).
FINITE_BOUND = 1e300


def _any(v):
    return ca.sum1(v) > 0


@lru_cache(maxsize=None)
def campaign_step(spec):
    """``step(acc[NACC], run[NRUN], theta_c[27], crit[5], noise[12]) -> (acc_next, y)``.

    ``y`` = [x_k (13), rotor speeds reaching the plant over the period's end (4)].
    Without ``spec.with_noise`` the ``noise`` input is absent.

    Parameters
    ----------
    spec : LoopSpec
        The loop structure (exponents, modes, terms included, segment and batch sizes).

    Returns
    -------
    casadi.Function
        ``cstep_<key>``: inputs ``acc``, ``run``, ``theta_c``, ``crit`` [, ``noise``],
        outputs ``acc_next`` (NACC) and ``y`` (17: state in m, m/s, quaternion, rad/s,
        then rotor speeds in rad/s).

    Raises
    ------
    ValueError
        ``spec.flip`` is not one of :data:`~quadsym.campaign.spec.FLIPS`.
    """
    if spec.flip not in FLIPS:
        raise ValueError(f"LoopSpec.flip = {spec.flip!r} must be one of {FLIPS}")
    st = spec.structure
    if st.motor_lag:
        raise ValueError("LoopSpec.structure.motor_lag must be False: a campaign flies each "
                         "run's own motor lag (with_lag)")
    ctrl = controller_function(st)
    acc = ca.SX.sym("acc", NACC)
    run_in = ca.SX.sym("run", NRUN)
    thc_in = ca.SX.sym("theta_c", len(CONTROLLER_THETA_NAMES))
    crit = ca.SX.sym("crit", len(CRITERIA_NAMES))
    run, thc = _with_fixed(run_in, RUN_PARAM_NAMES, spec.fixed, "run"), \
        _with_fixed(thc_in, CONTROLLER_THETA_NAMES, spec.fixed, "theta_c")
    R = Theta(run, RUN_PARAM_NAMES)
    C = Theta(crit, CRITERIA_NAMES)
    thp = run[0:len(PLANT_THETA_NAMES)]
    x = acc[0:layout.NX]
    mem = acc[layout.NX:layout.NX + layout.NMEM]
    w_m = acc[_I["wm1"]:_I["wm4"] + 1]
    w_prev = acc[_I["wp1"]:_I["wp4"] + 1]
    k = acc[_I["k"]]
    M = {n: acc[_I[n]] for n in METRIC_NAMES}
    h = thc[CONTROLLER_THETA_NAMES.index("h")]
    t = k * h
    ref = ca.vertcat(R.xd, R.yd, R.zd)

    ins = [acc, run_in, thc_in, crit]
    noise = None
    if spec.with_noise:
        nz = ca.SX.sym("noise", NNOISE)
        ins.append(nz)
        noise = (R.noise_p, R.noise_v, R.noise_att, R.noise_rate, nz)
    q_sign = None
    if spec.flip == "alternate":      # -q on odd samples
        q_sign = 1 - 2 * ca.fmod(k, 2)
    elif spec.flip == "reset":        # -q from the run's t_flip on
        q_sign = ca.if_else(t >= R.t_flip, -1.0, 1.0)
    lag = (R.lag_on, R.lag_a_half, R.lag_a, w_m) if spec.with_lag else None
    cl = closed_loop_period(ctrl, x, ref, mem, thc, thp, t, substeps=st.substeps,
                            disturbance=st.disturbance, noise=noise, q_sign=q_sign,
                            canonical=spec.flip == "canonical", delay=(R.delay, w_prev),
                            limits=(R.omega_min_p, R.omega_max_p), lag=lag,
                            reversible=st.rotor_limits == "ideal")
    w_cmd, mem_next, aux, w_del = cl.w_cmd, cl.mem_next, cl.aux, cl.w_delayed
    x_next, w_end = cl.x_next, cl.w_end

    # metrics on the true state x_k
    e = x[layout.P] - ref
    ae = ca.fabs(e)
    Om = x[layout.OMEGA]
    q = x[layout.Q]
    r33 = q[0] ** 2 - q[1] ** 2 - q[2] ** 2 + q[3] ** 2
    sat = ca.logic_or(aux[layout.aux_index("n_clipped")] > 0,
                      ca.logic_or(_any(w_del < R.omega_min_p), _any(w_del > R.omega_max_p)))
    in_win = t >= C.t_window
    new = dict(M)
    for i, a in enumerate("xyz"):
        new[f"t_out_{a}"] = ca.if_else(ae[i] > C.band, t, M[f"t_out_{a}"])
        new[f"res_{a}"] = ca.if_else(in_win, ca.fmax(M[f"res_{a}"], ae[i]), M[f"res_{a}"])
    new["res_norm"] = ca.if_else(in_win, ca.fmax(M["res_norm"], ca.norm_2(e)), M["res_norm"])
    new["min_r33"] = ca.fmin(M["min_r33"], r33)
    new["n_beyond_a1"] = M["n_beyond_a1"] + (r33 <= 0)
    new["a1_entered"] = ca.logic_or(M["a1_entered"], r33 > 0)
    new["n_a1_exits"] = M["n_a1_exits"] + ca.logic_and(M["a1_entered"], r33 <= 0)
    new["n_a1_window"] = M["n_a1_window"] + ca.logic_and(in_win, r33 <= 0)
    new["peak_w"] = ca.fmax(M["peak_w"], ca.mmax(w_end))
    new["n_sat"] = M["n_sat"] + sat
    new["peak_rate"] = ca.fmax(M["peak_rate"], ca.norm_2(Om))
    # attitude residuals as quadsym_analysis.precision.ultimate_bound defines them: the
    # error e the controller used (aux e0..e3) and Omega_e of the true rate and its Omega_d
    e_q = aux[layout.aux_index("e0"):layout.aux_index("e3") + 1]
    w_d = aux[layout.aux_index("Wd1"):layout.aux_index("Wd3") + 1]
    new["res_att"] = ca.if_else(in_win, ca.fmax(M["res_att"], ca.norm_2(e_q[1:4])), M["res_att"])
    new["res_rate"] = ca.if_else(in_win, ca.fmax(M["res_rate"],
                                                 ca.norm_2(angular_velocity_error(e_q, Om, w_d))),
                                 M["res_rate"])
    # freezing: non-finite (x_k or the command) or beyond the divergence bounds
    total = ca.sum1(x) + ca.sum1(w_cmd)
    bad_now = ca.logic_not(ca.fabs(total) <= FINITE_BOUND)
    div_now = ca.logic_or(ca.mmax(ae) > C.div_pos, ca.mmax(ca.fabs(Om)) > C.div_rate)
    active = k < C.n_samples
    fresh = ca.logic_and(ca.logic_and(ca.logic_not(M["stop"]), active), ca.logic_or(bad_now, div_now))
    stop = ca.logic_or(M["stop"], fresh)
    dyn_old = ca.vertcat(x, mem, w_m, w_prev)
    dyn_new = ca.vertcat(x_next, mem_next, w_end, w_cmd)
    met_old = ca.vertcat(*(M[n] for n in METRIC_NAMES[3:]))
    met_new = ca.vertcat(*(new[n] for n in METRIC_NAMES[3:]))
    cause = ca.if_else(fresh, ca.if_else(bad_now, 1, 2), M["cause"])
    t_stop = ca.if_else(fresh, t, M["t_stop"])
    hold = ca.logic_or(stop, k >= C.n_samples)
    acc_next = ca.vertcat(ca.if_else(hold, dyn_old, dyn_new), k + 1, stop, cause, t_stop,
                          ca.if_else(hold, met_old, met_new))
    outs = ca.cse([acc_next, ca.vertcat(x, w_end)])
    names = ["acc", "run", "theta_c", "crit"] + (["noise"] if spec.with_noise else [])
    return ca.Function(f"cstep_{spec.key()}", ins, outs, names, ["acc_next", "y"])


def _with_fixed(sym, names, fixed, which):
    values = {name: value for w, name, value in fixed if w == which}
    return ca.vertcat(*[ca.SX(values[n]) if n in values else sym[i] for i, n in enumerate(names)])


@lru_cache(maxsize=None)
def _batch_casadi(spec):
    step = campaign_step(spec)
    L, B = spec.segment, spec.batch
    F = step.mapaccum("acc", L, [0], [0])  # inputs: acc, run, thc, crit[, noise]
    acc0 = ca.MX.sym("acc0", NACC)
    run = ca.MX.sym("run", NRUN)
    thc = ca.MX.sym("theta_c", len(CONTROLLER_THETA_NAMES))
    crit = ca.MX.sym("crit", len(CRITERIA_NAMES))
    ins = [acc0, run, thc, crit]
    args = [acc0, ca.repmat(run, 1, L), ca.repmat(thc, 1, L), ca.repmat(crit, 1, L)]
    if spec.with_noise:
        nz = ca.MX.sym("noise", NNOISE, L)
        ins.append(nz)
        args.append(nz)
    A, _ = F(*args)
    seg = ca.Function("seg", ins, [A[:, -1]])
    return seg.map(f"cbatch_{spec.key()}", "serial", B, [2, 3], [])


_build_lock = threading.Lock()


def _new_batch_function(spec):
    with _build_lock:
        return NativeFunction(_batch_casadi(spec), flags=COMPILE_FLAGS)


_batch_functions = PerThread(_new_batch_function)


def batch_function(spec):
    """Compiled ``batch(acc0 (B, NACC), run (B, NRUN), theta_c, crit[, noise (B, L, 12)])
    -> acc (B, NACC)`` advancing ``spec.batch`` runs by ``spec.segment`` samples.

    One native instance per thread (the work vectors are not shared); the shared object
    is built once per machine (cached on disk by :mod:`quadsym.native`).

    Parameters
    ----------
    spec : LoopSpec
        The loop structure (exponents, modes, terms included, segment and batch sizes).

    Returns
    -------
    quadsym.native_function.NativeFunction
        The compiled batch function of this thread.
    """
    return _batch_functions.get(spec)


@lru_cache(maxsize=None)
def trajectory_function(spec, n):
    """One run over ``n`` samples, with per-sample output (CasADi VM, for tests and plots):
    ``traj(acc0, run, theta_c, crit[, noise (12, n)]) -> (acc (NACC, n), y (17, n))``.

    Parameters
    ----------
    spec : LoopSpec
        The loop structure (exponents, modes, terms included, segment and batch sizes).
    n : int
        Number of samples.

    Returns
    -------
    casadi.Function
        A ``mapaccum`` of :func:`campaign_step` over ``n`` samples.
    """
    step = campaign_step(spec)
    return step.mapaccum("traj", n, [0], [0])
