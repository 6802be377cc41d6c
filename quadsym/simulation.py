"""Sampled-data closed loop of section 4: controller at a fixed rate, ZOH, CasADi plant.

:func:`simulate` validates a run against its :class:`quadsym.Params`, flies the whole
horizon in one call (:func:`quadsym.horizon.horizon_function`: by default compiled
native code, built once and cached) and returns a :class:`Trajectory`.  Time k h: the
controller sees x_k, commands w_k, held for [k h, (k+1) h).
"""
import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from . import layout
from . import native
from .horizon import horizon_function
from .structure import LoopStructure
from .integrators import INTEGRATORS
from .params import (CONTROLLERS, DEFAULT_CONTROLLER, DISTURBANCE_MODES, OMEGA_D_MODES,
                     ParameterError, Params, Vehicle)
from .theta import PLANT_THETA_NAMES, controller_theta, plant_theta
from .validation import show, to_float
from .quaternion_numpy import quaternion_to_euler as _euler_np
from .errors import SimulationError  # noqa: F401  (its home is quadsym.errors; re-exported here)
from .defaults import MAX_SAMPLES

CSV_COLUMNS = ("t", "x", "y", "z", "vx", "vy", "vz", "q0", "q1", "q2", "q3", "wx", "wy", "wz",
               "phi", "theta", "psi", "T", "tau1", "tau2", "tau3", "w1", "w2", "w3", "w4",
               "xd", "yd", "zd")
#: Flights :func:`fly_many` runs side by side (the cores of this project's 2-core machine).
FLIGHT_THREADS = 2


@dataclass
class Trajectory:
    """A closed-loop run sampled at the controller instants t_k = k h (N samples).

    ``T``/``tau`` are what the clipped rotors produce (applied to the plant, before the
    disturbance); ``T_cmd``/``tau_cmd`` what (26)/(32) asked for; ``aux`` all
    diagnostics (layout.AUX_NAMES).

    Parameters
    ----------
    t : numpy.ndarray
        Sample times t_k = k h (N,) (s).
    p : numpy.ndarray
        Position (N, 3) in the inertial NED frame (m).
    v : numpy.ndarray
        Velocity (N, 3) in the inertial NED frame (m/s).
    q : numpy.ndarray
        Attitude quaternion (N, 4), scalar first, body -> inertial (eq. 4).
    omega : numpy.ndarray
        Body angular velocity Omega (N, 3) (rad/s).
    w : numpy.ndarray
        Commanded rotor speeds omega_1..omega_4 (N, 4) (rad/s), held over each period.
    T : numpy.ndarray
        Total thrust the rotors produce (N,) (N), eq. (10).
    tau : numpy.ndarray
        Torques the rotors produce (N, 3) (N m), eq. (10).
    T_cmd : numpy.ndarray
        Desired thrust T_d of eq. (26) (N,) (N).
    tau_cmd : numpy.ndarray
        Torque tau asked for by eq. (32) (N, 3) (N m).
    ref : numpy.ndarray
        Set-point p_d (N, 3) (m), eq. (53) by default.
    aux : numpy.ndarray
        All controller diagnostics (N, len(AUX_NAMES)), columns in the order of
        :data:`quadsym.layout.AUX_NAMES` (SI units).
    meta : dict
        How the run was made (controller, disturbance, duration in s, rate_hz in Hz,
        Omega_d mode, ..., ``x_final`` the state after the last period).
    w_motor : numpy.ndarray or None
        With a motor lag (``Vehicle.motor_tau > 0``): the speeds the motors turn at t_k
        (N, 4) (rad/s), which lag ``w``; ``T`` and ``tau`` are then those of the command.
        None without a lag (the motors turn at ``w``).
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
    w_motor: np.ndarray = None

    @cached_property
    def euler(self):
        """(N, 3) roll, pitch, yaw (rad) by eq. (6) (computed once: a trajectory is a
        result, its arrays are not meant to be changed)."""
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
        """(N,) the diagnostic ``name`` of :data:`quadsym.layout.AUX_NAMES`.

        Parameters
        ----------
        name : str
            One of :data:`quadsym.layout.AUX_NAMES` (e.g. ``"T_d"``, N; ``"mux"``, m/s^2).

        Returns
        -------
        numpy.ndarray
            That column of ``aux`` (N,), in the diagnostic's unit.
        """
        return self.aux[:, layout.aux_index(name)]

    def table(self):
        """(N, len(CSV_COLUMNS)) array in the order of :data:`CSV_COLUMNS`.

        Returns
        -------
        numpy.ndarray
            t (s), p (m), v (m/s), q, omega (rad/s), Euler angles (rad), T (N), tau (N m),
            w (rad/s) and the set-point (m), one row per sample.
        """
        return np.column_stack([self.t, self.p, self.v, self.q, self.omega, self.euler,
                                self.T, self.tau, self.w, self.ref])

    def to_csv(self, path):
        """Write :data:`CSV_COLUMNS` (SI units, rad) with a header row.

        Parameters
        ----------
        path : str or Path or file-like
            The CSV file to write (overwritten).
        """
        np.savetxt(path, self.table(), delimiter=",", header=",".join(CSV_COLUMNS),
                   comments="", fmt="%.10g")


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
    motor_lag = plant_vehicle.motor_tau > 0
    if motor_lag and integrator != "rk4":
        raise ParameterError(f"integrator = {integrator!r}: a motor lag (Vehicle.motor_tau = "
                             f"{plant_vehicle.motor_tau!r} s) is flown with 'rk4' only")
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
    structure = LoopStructure.of(replace(params, config=config, scenario=scenario), controller,
                                 integrator=integrator, substeps=int(substeps), motor_lag=motor_lag)
    horizon = dict(n=n, structure=structure, compiled=bool(compiled),
                   h_cvodes=h if integrator == "cvodes" else None)
    # with a lag the motors start at the nominal hover speed (as in a campaign)
    x0 = scenario.initial_state()
    if motor_lag:
        x0 = np.concatenate([x0, np.full(layout.NU, params.vehicle.hover_rotor_speed)])
    return dict(n=n, t=t, ref=ref, thc=thc, thp=thp, config=config, scenario=scenario,
                duration=duration, horizon=horizon, rotor_limits=params.vehicle.rotor_limits,
                x0=x0, motor_lag=motor_lag)


def prebuild(runs, workers=None):
    """Build the compiled horizons of several :func:`simulate` calls at once, in parallel.

    ``runs`` is a list of dicts of :func:`simulate` keyword arguments.  Builds already
    cached cost a lookup; the missing ones are made on ``workers`` processes (default: the
    CPU count), so a command that flies many configurations compiles them side by side.
    Returns the number of builds that were missing.

    Parameters
    ----------
    runs : list of dict
        Keyword arguments of :func:`simulate`, one dict per run (validated as it would).
    workers : int, optional
        Number of build processes (default: the CPU count).

    Returns
    -------
    int
        The number of compiled horizons that were missing (and were built).

    Raises
    ------
    quadsym.params.ParameterError
        If a run has an unknown or invalid argument.
    """
    import inspect
    defaults = {k: v.default for k, v in inspect.signature(simulate).parameters.items()}
    specs = []
    for kw in runs:
        unknown = set(kw) - set(defaults)
        if unknown:
            raise ParameterError(f"prebuild: unknown simulate() arguments {sorted(unknown)}")
        hz = _plan(**dict(defaults, **kw))["horizon"]
        st = hz["structure"]
        if hz["compiled"] and st.integrator == "rk4":
            spec = ("quadsym.horizon:horizon_job", dict(structure=st.to_dict()))
            if spec not in specs:
                specs.append(spec)
    return native.build_parallel(specs, workers)


def fly_many(fly, items, threads=None):
    """``fly(item)`` for every item, in order, two at a time (a generator).

    ``fly`` calls :func:`simulate`, whose compiled loop runs without the GIL (ctypes), so
    ``threads`` threads (default :data:`FLIGHT_THREADS`, at most the CPU count) use the
    cores; every CasADi and numpy step in between is the one it would be in a plain loop,
    and so are the results.  Flights not yet started are cancelled when the caller stops
    early (an exception or an interrupt).

    Parameters
    ----------
    fly : callable
        ``fly(item)``, typically a call of :func:`simulate`; its result is yielded.
    items : iterable
        The items to fly, in order.
    threads : int, optional
        Number of flights side by side, >= 1 (default :data:`FLIGHT_THREADS`; at most
        the CPU count).

    Yields
    ------
    object
        ``fly(item)`` for each item, in the order of ``items``.

    Raises
    ------
    quadsym.params.ParameterError
        If ``threads`` is not an integer >= 1.
    """
    from concurrent.futures import ThreadPoolExecutor
    import os
    n = FLIGHT_THREADS if threads is None else threads
    if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
        raise ParameterError(f"threads = {show(threads)} must be an integer >= 1")
    pool = ThreadPoolExecutor(max_workers=max(1, min(n, os.cpu_count() or 1)))
    try:
        futures = [pool.submit(fly, item) for item in items]
        for i in range(len(futures)):
            fut, futures[i] = futures[i], None      # a result is the caller's once yielded
            yield fut.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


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
        The plant integrator over each controller period (quadsym.integrators).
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
        The run sampled at the controller instants t_k = k h (SI units).

    Raises
    ------
    quadsym.params.ParameterError
        If an argument is invalid.
    SimulationError
        If the integrator fails or a state or command is not finite.
    """
    plan = _plan(controller, disturbance, duration, rate_hz, omega_d, params, integrator,
                 substeps, compiled, plant_vehicle, effectiveness)
    n, t, ref, thc, thp = (plan[k] for k in ("n", "t", "ref", "thc", "thp"))
    config, scenario, duration = plan["config"], plan["scenario"], plan["duration"]
    F = horizon_function(**plan["horizon"])
    x_all = np.empty((n + 1, plan["x0"].size))   # x_0 .. x_n; the run writes x_1 .. x_n
    x_all[0] = plan["x0"]
    try:
        Y = F(x_all[0], np.zeros(layout.NMEM), t, ref, thc, thp, x_all[1:])
    except RuntimeError as exc:
        raise SimulationError(f"{integrator} integration failed: {str(exc).splitlines()[-1]}") from exc
    xs = x_all[:-1, :layout.NX]
    w_motor = x_all[:-1, layout.NX:] if plan["motor_lag"] else None
    # A non-finite state stays non-finite through the plant (no clipping there), so the
    # final state and one sum over the commands detect any NaN/Inf; an overflowing sum
    # only sends us to the exact check.
    if not (np.all(np.isfinite(x_all[-1])) and np.isfinite(Y.sum())):
        bad = ~np.all(np.isfinite(np.column_stack([x_all[:-1], Y])), axis=1)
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
                  integrator=integrator, motor_tau=plan["thp"][PLANT_THETA_NAMES.index("motor_tau")],
                  substeps=substeps, x_final=x_all[-1, :layout.NX].copy()),
        w_motor=w_motor)
