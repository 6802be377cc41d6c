"""Sampled-data closed loop of section 4: controller at a fixed rate, ZOH, CasADi plant.

The whole horizon is one CasADi call: the closed-loop step (controller then one plant
period) is ``mapaccum``-ed over N samples and, by default, compiled to native code once
(cached).  Time k h: the controller sees x_k, commands w_k, held for [k h, (k+1) h).
"""
import math
import threading
from dataclasses import dataclass, field, replace
from functools import lru_cache

import casadi as ca
import numpy as np

from . import layout
from . import native
from .native import NativeFunction
from .controller import (DEFAULT_BACKWARD_START, DEFAULT_ROTOR_LIMITS, controller_function,
                         hoist_parameters)
from .closed_loop import closed_loop_period
from .integrators import INTEGRATORS
from .params import (CONTROLLERS, DEFAULT_CONTROLLER, DISTURBANCE_MODES, OMEGA_D_MODES,
                     ControllerConfig, ParameterError, Params, Vehicle)
from .theta import CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES, controller_theta, plant_theta
from .validation import show, to_float
from .quaternion_numpy import quaternion_to_euler as _euler_np

CSV_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "q0", "q1", "q2", "q3", "wx", "wy", "wz",
               "phi", "theta", "psi", "T", "tau1", "tau2", "tau3", "w1", "w2", "w3", "w4",
               "xd", "yd", "zd")


COMPILE_FLAGS = ("-O3", "-fno-math-errno", "-fno-semantic-interposition")
#: Largest run simulate() accepts (states, commands and diagnostics take ~900 bytes a sample).
MAX_SAMPLES = 5_000_000
#: Unrolled iterations per level of the mapaccum tower.  CasADi's default (10) gives
#: five levels for 40,000 samples, and every level copies its block of results once
#: more; 40 gives three levels and was measured ~20% faster (tests/benchmarks/
#: bench_simulate.py; 200, 400 and 2000 no faster, and slower to compile).
MAPACCUM_BASE = 40


#: The modules whose code shapes the compiled closed loop (their source is part of the
#: cache key: an edit of any of them rebuilds; an edit elsewhere, e.g. a report, does not).
#: tests/test_native_cache.py checks that building the loop loads no other quadsym module.
BUILDER_MODULES = ("quadsym.layout", "quadsym.params", "quadsym.theta", "quadsym.validation",
                   "quadsym.powers", "quadsym.quaternion", "quadsym.model", "quadsym.position_control",
                   "quadsym.desired_attitude", "quadsym.attitude_control", "quadsym.attitude_law",
                   "quadsym.omega_d", "quadsym.controller", "quadsym.integrators",
                   "quadsym.closed_loop", "quadsym.simulation", "quadsym.native",
                   "quadsym.quaternion_numpy")


class SimulationError(RuntimeError):
    """The simulation produced non-finite numbers or the integrator failed."""


@dataclass
class Trajectory:
    """A closed-loop run sampled at the controller instants t_k = k h (N samples).

    ``T``/``tau`` are what the clipped rotors produce (applied to the plant, before the
    disturbance); ``T_cmd``/``tau_cmd`` what (26)/(32) asked for; ``aux`` all
    diagnostics (layout.AUX_NAMES).
    """

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    w: np.ndarray
    T: np.ndarray
    tau: np.ndarray
    T_cmd: np.ndarray
    tau_cmd: np.ndarray
    ref: np.ndarray
    aux: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def euler(self):
        """(N, 3) roll, pitch, yaw (rad) by eq. (6)."""
        return _euler_np(self.q)

    @property
    def desired_euler(self):
        """(N, 3) phi_d, theta_d, psi_d (rad) of eq. (26), from the desired quaternion (27)."""
        return _euler_np(self.aux[:, layout.aux_index("qd0"):layout.aux_index("qd3") + 1])

    @property
    def n_clipped(self):
        """(N,) number of rotors whose omega^2 was clipped at each sample."""
        return self.aux[:, layout.aux_index("n_clipped")]

    def aux_column(self, name):
        """(N,) the diagnostic ``name`` of :data:`quadsym.layout.AUX_NAMES`."""
        return self.aux[:, layout.aux_index(name)]

    def table(self):
        """(N, len(CSV_COLUMNS)) array in the order of :data:`CSV_COLUMNS`."""
        return np.column_stack([self.t, self.p, self.v, self.q, self.omega, self.euler,
                                self.T, self.tau, self.w, self.ref])

    def to_csv(self, path):
        """Write :data:`CSV_COLUMNS` (SI units, rad) with a header row."""
        np.savetxt(path, self.table(), delimiter=",", header=",".join(CSV_COLUMNS),
                   comments="", fmt="%.10g")


@lru_cache(maxsize=None)
def closed_loop_step(exponents, omega_d_mode, exact_floor, integrator, substeps, h_cvodes,
                     with_disturbance=True, attitude_law=ControllerConfig.attitude_law, hysteresis_band=None,
                     rotor_limits=DEFAULT_ROTOR_LIMITS, backward_start=DEFAULT_BACKWARD_START):
    """``(cl_step, cl_params)``: one closed-loop period split at the parameters.

    ``cl_params(theta_c, theta_p) -> phi`` holds every parameter-only subexpression of the
    controller and the plant period (:func:`quadsym.controller.hoist_parameters`);
    ``cl_step(x, mem, t, ref, phi) -> (x_next, mem_next, y)``, y = [w; aux], the rest,
    so a run evaluates cos(psi_d/2), beta_1^(1/r_2), J^-1 ... once, not every sample.
    (With CVODES the plant is an MX integrator: phi is then just [theta_c; theta_p].)
    ``attitude_law``, ``hysteresis_band``, ``rotor_limits``, ``backward_start``: see
    :func:`quadsym.controller.controller_function`.
    """
    ctrl = controller_function(exponents, omega_d_mode, exact_floor, attitude_law=attitude_law,
                               rotor_limits=rotor_limits, backward_start=backward_start,
                               **({} if hysteresis_band is None else {"hysteresis_band": hysteresis_band}))
    Sym = ca.SX if integrator == "rk4" else ca.MX
    x = Sym.sym("x", layout.NX)
    mem = Sym.sym("mem", layout.NMEM)
    t = Sym.sym("t")
    ref = Sym.sym("ref", layout.NREF)
    nc, npl = len(CONTROLLER_THETA_NAMES), len(PLANT_THETA_NAMES)
    thc, thp = Sym.sym("theta_c", nc), Sym.sym("theta_p", npl)
    if Sym is ca.MX:   # the integrator is a black box: phi = [theta_c; theta_p]
        phi = Sym.sym("phi", nc + npl)
        phi_expr, thc_in, thp_in = ca.vertcat(thc, thp), phi[:nc], phi[nc:]
    else:
        thc_in, thp_in = thc, thp
    cl = closed_loop_period(ctrl, x, ref, mem, thc_in, thp_in, t, integrator, substeps, h_cvodes,
                            with_disturbance, reversible=rotor_limits == "ideal")
    outs = [cl.x_next, cl.mem_next, ca.vertcat(cl.w_cmd, cl.aux)]
    if Sym is ca.SX:
        # common subexpressions across the four RK4 stages and the controller, then the
        # parameter-only ones out of the sample loop
        phi, phi_expr, outs = hoist_parameters(outs, ca.vertcat(thc, thp))
    cl_params = ca.Function("cl_params", [thc, thp], [phi_expr], ["theta_c", "theta_p"], ["phi"])
    cl_step = ca.Function("cl_step", [x, mem, t, ref, phi], outs,
                          ["x", "mem", "t", "ref", "phi"], ["x_next", "mem_next", "y"])
    return cl_step, cl_params


def horizon_key(n, exponents, omega_d_mode, exact_floor, integrator="rk4", substeps=1,
                with_disturbance=True, attitude_law=ControllerConfig.attitude_law, hysteresis_band=None,
                rotor_limits=DEFAULT_ROTOR_LIMITS, backward_start=DEFAULT_BACKWARD_START):
    """What determines the generated code of a compiled horizon (the cache key of its build)."""
    return dict(kind="closed_loop_horizon", n=int(n), exponents=list(exponents),
                omega_d=omega_d_mode, exact_floor=float(exact_floor), integrator=integrator,
                substeps=int(substeps), with_disturbance=bool(with_disturbance),
                attitude_law=attitude_law,
                hysteresis_band=None if hysteresis_band is None else float(hysteresis_band),
                rotor_limits=rotor_limits, backward_start=backward_start,
                mapaccum_base=MAPACCUM_BASE, builders=native.source_version(*BUILDER_MODULES))


def horizon_job(n, exponents, omega_d_mode, exact_floor, integrator="rk4", substeps=1,
                with_disturbance=True, attitude_law=ControllerConfig.attitude_law, hysteresis_band=None,
                rotor_limits=DEFAULT_ROTOR_LIMITS, backward_start=DEFAULT_BACKWARD_START):
    """The :func:`quadsym.native.build` job of a compiled horizon; the mapaccum graph and its
    C are made only if the build is not cached."""
    key = horizon_key(n, exponents, omega_d_mode, exact_floor, integrator, substeps,
                      with_disturbance, attitude_law, hysteresis_band, rotor_limits, backward_start)

    def make():
        step, _ = closed_loop_step(exponents, omega_d_mode, exact_floor, integrator, substeps,
                                   None, with_disturbance, attitude_law, hysteresis_band,
                                   rotor_limits, backward_start)
        return step.mapaccum("closed_loop", n, [0, 1], [0, 1], {"base": MAPACCUM_BASE})
    return dict(stem="closed_loop", key=key,
                **NativeFunction.job("closed_loop", key, make, flags=COMPILE_FLAGS))


@lru_cache(maxsize=16)   # each entry holds a loaded library and n-sized parameter tiles
def horizon_function(n, exponents, omega_d_mode, exact_floor, integrator="rk4", substeps=1,
                     h_cvodes=None, compiled=True, with_disturbance=True, attitude_law=ControllerConfig.attitude_law,
                     hysteresis_band=None, rotor_limits=DEFAULT_ROTOR_LIMITS,
                     backward_start=DEFAULT_BACKWARD_START):
    """The closed loop over ``n`` samples as one CasADi Function (mapaccum).

    Returns ``run(x0, mem0, t (n,), ref (n, 3), theta_c, theta_p, X) -> Y`` that writes
    X (n, 13) = x_1 .. x_n into the given array and returns Y (n, 4 + NAUX); the memory
    history is not kept.  The parameter-only part ``phi`` is evaluated once per run.
    Compiled: the generated C of the mapaccum is called through ctypes on numpy buffers
    (:class:`quadsym.native.NativeFunction`), built only if the cache (keyed on
    :func:`horizon_key`) does not hold it; otherwise CasADi's virtual machine evaluates
    the same Function.
    """
    step, params = closed_loop_step(exponents, omega_d_mode, exact_floor, integrator, substeps,
                                    h_cvodes, with_disturbance, attitude_law, hysteresis_band,
                                    rotor_limits, backward_start)
    if compiled and integrator == "rk4":
        job = horizon_job(n, exponents, omega_d_mode, exact_floor, integrator, substeps,
                          with_disturbance, attitude_law, hysteresis_band, rotor_limits,
                          backward_start)
        native_fn = NativeFunction(None, _build=native.build(**job))
        tiled = threading.local()   # phi repeated n times (mapaccum maps it)

        def run(x0, mem0, t, ref, thc, thp, X):
            th = np.concatenate([thc, thp])
            if not (hasattr(tiled, "th") and np.array_equal(tiled.th, th)):
                phi = np.array(params(thc, thp)).reshape(-1)
                if not hasattr(tiled, "phi"):   # allocated once: refilling beats page faults
                    tiled.phi = np.empty((n, phi.size))
                    tiled.mem = np.empty((n, layout.NMEM))   # memory history, discarded
                tiled.phi[:], tiled.th = phi, th
            return native_fn(x0, mem0, t, ref, tiled.phi, out=[X, tiled.mem, None])[2]
    else:
        F = step.mapaccum("closed_loop", n, [0, 1], [0, 1], {"base": MAPACCUM_BASE})

        def run(x0, mem0, t, ref, thc, thp, X):
            Xc, _, Y = F(x0, mem0, t[None, :], ref.T, params(thc, thp))
            X[:] = np.array(Xc).T
            return np.array(Y).T
    return run


def _check_positive(name, value):
    """A keyword's finite number > 0 as a float (bools, strings, NaN, Inf, 10**400 rejected)."""
    f = to_float(value)
    if f is None or not (math.isfinite(f) and f > 0):
        kind = "" if f is not None else f" (not {type(value).__name__})"
        raise ParameterError(f"{name} = {show(value)} must be a finite number > 0{kind}")
    return f


def _check_choice(name, value, choices):
    if not (isinstance(value, str) and value in choices):
        raise ParameterError(f"{name} = {show(value)} must be one of {choices}")


def _plan(controller, disturbance, duration, rate_hz, omega_d, params, integrator, substeps,
          compiled, plant_vehicle, effectiveness):
    """Validate :func:`simulate`'s arguments (None = from ``params``); the run's grid,
    parameters and horizon."""
    params = Params() if params is None else params
    if not isinstance(params, Params):
        raise ParameterError(f"params = {show(params)} must be a quadsym.Params")
    _check_choice("controller", controller, CONTROLLERS)
    _check_choice("integrator", integrator, INTEGRATORS)
    if disturbance is not None:
        _check_choice("disturbance", disturbance, DISTURBANCE_MODES)
    if omega_d is not None:
        _check_choice("omega_d", omega_d, OMEGA_D_MODES)
    if not (isinstance(substeps, (int, np.integer)) and not isinstance(substeps, (bool, np.bool_))
            and substeps >= 1):
        raise ParameterError(f"substeps = {show(substeps)} must be an integer >= 1")
    if not isinstance(compiled, (bool, np.bool_)):
        raise ParameterError(f"compiled = {show(compiled)} must be True or False")
    config, scenario = params.config, params.scenario
    if rate_hz is not None:
        rate_hz = _check_positive("rate_hz", rate_hz)
    duration = scenario.duration if duration is None else _check_positive("duration", duration)
    # a keyword that changes the params replaces that field (and is validated with it)
    kw = {k: v for k, v in (("rate_hz", rate_hz), ("omega_d", omega_d))
          if v is not None and v != getattr(config, k)}
    if kw:
        config = replace(config, **kw)
    if disturbance is not None and disturbance != scenario.disturbance:
        scenario = replace(scenario, disturbance=disturbance)
    gains = params.gains_for(controller)
    plant_vehicle = params.vehicle if plant_vehicle is None else plant_vehicle
    if not isinstance(plant_vehicle, Vehicle):
        raise ParameterError(f"plant_vehicle = {show(plant_vehicle)} must be a quadsym.Vehicle")
    if plant_vehicle.rotor_limits != params.vehicle.rotor_limits:
        raise ParameterError(f"plant_vehicle.rotor_limits = {plant_vehicle.rotor_limits!r} must equal "
                             f"params.vehicle.rotor_limits = {params.vehicle.rotor_limits!r} (one "
                             "actuator model drives both the controller and the plant)")
    samples = duration * config.rate_hz
    if not samples <= MAX_SAMPLES + 0.5:
        raise ParameterError(f"duration * rate_hz = {samples:.6g} samples must be <= {MAX_SAMPLES:,} "
                             f"(about {MAX_SAMPLES * 900 / 1e9:.1f} GB of results)")
    n = int(round(samples))
    if n < 1:
        raise ParameterError(f"duration * rate_hz = {samples!r} must give >= 1 sample")
    h = config.h
    t = np.arange(n) * h
    ref = scenario.reference_at(t)
    thc = controller_theta(params.vehicle, gains, config)
    thp = plant_theta(plant_vehicle, scenario, effectiveness)
    horizon = (n, gains.exponents(), config.omega_d, config.exact_floor, integrator, substeps,
               h if integrator == "cvodes" else None, compiled, scenario.disturbance != "none",
               config.attitude_law, config.hysteresis_band, params.vehicle.rotor_limits,
               config.backward_start)
    return dict(n=n, t=t, ref=ref, thc=thc, thp=thp, config=config, scenario=scenario,
                duration=duration, horizon=horizon, rotor_limits=params.vehicle.rotor_limits)


def prebuild(runs, workers=None):
    """Build the compiled horizons of several :func:`simulate` calls at once, in parallel.

    ``runs`` is a list of dicts of :func:`simulate` keyword arguments.  Builds already
    cached cost a lookup; the missing ones are made on ``workers`` processes (default: the
    CPU count), so a command that flies many configurations compiles them side by side.
    Returns the number of builds that were missing.
    """
    import inspect
    defaults = {k: v.default for k, v in inspect.signature(simulate).parameters.items()}
    specs = []
    for kw in runs:
        unknown = set(kw) - set(defaults)
        if unknown:
            raise ParameterError(f"prebuild: unknown simulate() arguments {sorted(unknown)}")
        (n, exponents, mode, floor, integrator, substeps, _, compiled, dist, law, band, rotors,
         start) = _plan(**dict(defaults, **kw))["horizon"]
        if compiled and integrator == "rk4":
            spec = ("quadsym.simulation:horizon_job",
                    dict(n=n, exponents=tuple(exponents), omega_d_mode=mode, exact_floor=floor,
                         integrator=integrator, substeps=substeps, with_disturbance=dist,
                         attitude_law=law, hysteresis_band=band, rotor_limits=rotors,
                         backward_start=start))
            if spec not in specs:
                specs.append(spec)
    return native.build_parallel(specs, workers)


def simulate(controller=DEFAULT_CONTROLLER, disturbance=None, duration=None, rate_hz=None,
             omega_d=None, params=None, integrator=INTEGRATORS[0], substeps=1, compiled=True,
             plant_vehicle=None, effectiveness=(1.0, 1.0, 1.0, 1.0)):
    """Fly the section 4 scenario (or ``params.scenario``) in closed loop.

    Every keyword left at None is taken from ``params`` (default: the paper's
    :class:`quadsym.Params`); a keyword given overrides it.

    Parameters
    ----------
    controller : "ft" or "pd"
        Finite-time controller (16), (32) or the PD baseline of Remark 3.
    disturbance : "none", "torque" or "accel", optional
        Section 4.2's d(t) as a torque in N m (as printed) or as an angular
        acceleration in rad/s^2 (i.e. the torque J d(t)); default
        ``params.scenario.disturbance``.
    duration : float, optional
        Seconds simulated (N = round(duration * rate_hz) samples); default
        ``params.scenario.duration``.
    rate_hz : float, optional
        Controller rate (Hz); the plant is integrated over each period with ZOH inputs;
        default ``params.config.rate_hz``.
    omega_d : str, optional
        How Omega_d and its derivative are obtained (quadsym.omega_d); default
        ``params.config.omega_d``.
    params : quadsym.Params, optional
        The attitude law (the paper's, or the sign-invariant hybrid one) is
        ``params.config.attitude_law`` (quadsym.attitude_law); clipped or ideal rotors
        ``params.vehicle.rotor_limits``; the backward-difference start-up
        ``params.config.backward_start``.
    integrator : "rk4" or "cvodes"
    substeps : int
        RK4 steps per controller period.
    compiled : bool
        Compile the horizon function to native code (needs a C compiler; cached).
    plant_vehicle : quadsym.Vehicle, optional
        The true vehicle, if it differs from the controller's nominal ``params.vehicle``.
    effectiveness : 4 floats in [0, 1]
        Rotor loss of effectiveness in the plant.

    Returns
    -------
    Trajectory
    """
    plan = _plan(controller, disturbance, duration, rate_hz, omega_d, params, integrator,
                 substeps, compiled, plant_vehicle, effectiveness)
    n, t, ref, thc, thp = (plan[k] for k in ("n", "t", "ref", "thc", "thp"))
    config, scenario, duration = plan["config"], plan["scenario"], plan["duration"]
    F = horizon_function(*plan["horizon"])
    x_all = np.empty((n + 1, layout.NX))      # x_0 .. x_n; the run writes x_1 .. x_n
    x_all[0] = scenario.initial_state()
    try:
        Y = F(x_all[0], np.zeros(layout.NMEM), t, ref, thc, thp, x_all[1:])
    except RuntimeError as exc:
        raise SimulationError(f"{integrator} integration failed: {str(exc).splitlines()[-1]}") from exc
    xs = x_all[:-1]
    # A non-finite state stays non-finite through the plant (no clipping there), so the
    # final state and one sum over the commands detect any NaN/Inf; an overflowing sum
    # only sends us to the exact check.
    if not (np.all(np.isfinite(x_all[-1])) and np.isfinite(Y.sum())):
        bad = ~np.all(np.isfinite(np.column_stack([xs, Y])), axis=1)
        if bad.any() or not np.all(np.isfinite(x_all[-1])):
            k = int(np.argmax(bad)) if bad.any() else n - 1
            raise SimulationError(f"non-finite state or command at t = {t[k]:.6g} s (sample {k})")
    aux = Y[:, layout.NU:]
    ai = layout.aux_index
    return Trajectory(
        t=t, p=xs[:, layout.P], v=xs[:, layout.V], q=xs[:, layout.Q], omega=xs[:, layout.OMEGA],
        w=Y[:, :layout.NU], T=aux[:, ai("T")], tau=aux[:, ai("tau1"):ai("tau3") + 1],
        T_cmd=aux[:, ai("T_d")], tau_cmd=aux[:, ai("tau1_cmd"):ai("tau3_cmd") + 1], ref=ref, aux=aux,
        meta=dict(controller=controller, disturbance=scenario.disturbance,
                  duration=duration, rate_hz=config.rate_hz, omega_d=config.omega_d,
                  attitude_law=config.attitude_law,
                  rotor_limits=plan["rotor_limits"], backward_start=config.backward_start,
                  integrator=integrator,
                  substeps=substeps, x_final=x_all[-1].copy()))
