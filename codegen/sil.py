"""Software in the loop: the compiled C controller flies the CasADi plant.

The C export (built with the strict flags, called through its public API) is stepped
at the controller rate; between samples the plant is integrated by
:func:`quadsym.integrators.plant_step_function` (RK4, zero-order hold, compiled), the
same plant step the all-Python closed loop :func:`quadsym.simulation.simulate` uses.
The two trajectories are then compared sample by sample.
"""
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import quadsym

from quadsym import layout
from quadsym.native_function import NativeFunction
from quadsym.integrators import plant_step_function
from quadsym.outputs import atomic_file, check_file_destination
from quadsym.params import DEFAULT_CONTROLLER, NO_DISTURBANCE, Params
from quadsym.closed_loop import lagged_plant_step_function
from quadsym.theta import plant_theta
from quadsym.horizon import COMPILE_FLAGS
from quadsym.simulation import simulate

from .build import CController
from .export import export_c

#: Columns of the CSV written by :func:`write_csv` (SI units; rc = C return code).
CSV_COLUMNS = ("t", "x", "y", "z", "x_py", "y_py", "z_py", "w1", "w2", "w3", "w4", "rc")

#: Largest accepted ``|p_C - p_python|`` (m) over the run, per precision (docs/c_export.md, Tolerances).
POSITION_TOLERANCE = {"double": 1e-6, "float": 1e-3}


@dataclass
class SilResult:
    """What :func:`sil` flew: the C-controlled trajectory and the all-Python reference.

    Parameters
    ----------
    t : numpy.ndarray, shape (N,)
        Sample times t_k (s).
    x : numpy.ndarray, shape (N, 13)
        States under the C controller at t_k: position (m), velocity (m/s), quaternion,
        body rate (rad/s).
    w : numpy.ndarray, shape (N, 4)
        Rotor speeds the C controller commanded (rad/s).
    rc : numpy.ndarray of int, shape (N,)
        C return codes (0 = step accepted).
    reference : quadsym.simulation.Trajectory
        The all-Python closed loop (:func:`quadsym.simulation.simulate`).
    precision : "double" or "float"
        The C export's arithmetic type.
    x_same_loop : numpy.ndarray, shape (N, 13), optional
        States under :class:`quadsym.Controller` in this same plant loop (m, m/s,
        quaternion, rad/s), if asked for (``same_loop``); else None.
    """

    t: np.ndarray
    x: np.ndarray            # (N, 13) states under the C controller, at t_k
    w: np.ndarray            # (N, 4) C rotor speeds
    rc: np.ndarray           # (N,) C return codes
    reference: object        # quadsym Trajectory of the all-Python closed loop
    precision: str
    x_same_loop: np.ndarray = None   # (N, 13) Python controller in this same loop, if asked

    @property
    def same_loop_error(self):
        """``max |x - x_same_loop|``: C against the Python controller in the same loop (None if not computed)."""
        return None if self.x_same_loop is None else float(np.max(np.abs(self.x - self.x_same_loop)))

    @property
    def position_error(self):
        """``max_k |p_C(t_k) - p_python(t_k)|`` (m)."""
        return float(np.max(np.abs(self.x[:, layout.P] - self.reference.p)))

    @property
    def rotor_speed_error(self):
        """``max_k |w_C - w_python|`` (rad/s)."""
        return float(np.max(np.abs(self.w - self.reference.w)))

    @property
    def attitude_error(self):
        """max_k of the angle (rad) between the two attitudes.

        ``theta = 4 arcsin(|q_a - s q_b| / 2)``, s = sign(q_a . q_b) (q and -q are one
        attitude): accurate for small angles, where ``2 arccos(|q_a . q_b|)`` cannot resolve
        less than 2 arccos(1 - 2^-52) = 4.2e-8 rad.
        """
        qa, qb = self.x[:, layout.Q], self.reference.q
        s = np.where(np.sum(qa * qb, axis=1) < 0, -1.0, 1.0)[:, None]
        chord = np.linalg.norm(qa - s * qb, axis=1)
        return float(np.max(4 * np.arcsin(np.clip(chord / 2, 0, 1))))

    def ok(self, tolerance=None):
        """Whether every step was accepted and the positions agree within ``tolerance``.

        Parameters
        ----------
        tolerance : float, optional
            Largest accepted :attr:`position_error` (m); default
            :data:`POSITION_TOLERANCE` of the precision.

        Returns
        -------
        bool
            True if all return codes are 0 and ``max |p_C - p_python| <= tolerance``.
        """
        tol = POSITION_TOLERANCE[self.precision] if tolerance is None else tolerance
        return bool(np.all(self.rc == 0)) and self.position_error <= tol


def sil(controller=DEFAULT_CONTROLLER, omega_d=None, precision="double", disturbance=None,
        duration=None, rate_hz=None, params=None, export_dir=None, same_loop=False):
    """Fly the section 4 scenario with the C controller; compare with :func:`simulate`.

    Parameters
    ----------
    controller : "ft" or "pd"
        Finite-time controller (16), (32) or the PD baseline of Remark 3.
    omega_d : str, optional
        Omega_d mode (default ``params.config.omega_d``), fixed in the export.
    precision : "double" or "float"
        Arithmetic type of the compiled controller.
    disturbance : "none", "torque" or "accel", optional
        Section 4.2's d(t) in the plant; default ``params.scenario.disturbance``.
    duration : float, optional
        Seconds (default ``params.scenario.duration``).
    rate_hz : float, optional
        Controller rate (Hz; default ``params.config.rate_hz``); written into the struct's
        ``h`` at run time.
    params : quadsym.Params, optional
        Vehicle, gains, scenario and configuration (the paper's section 4 if omitted).
    export_dir : path, optional
        Where to export and build (a temporary directory if omitted).
    same_loop : bool
        Also fly :class:`quadsym.Controller` in this same loop (same plant calls), which
        separates the controller from the plant's evaluation order: ``simulate``
        evaluates the plant fused with the controller (CSE across both), which differs
        from a separate plant call in the last bits, and the backward/exact Omega_d
        closed loops amplify such differences exponentially (docs/paper_notes.md, note 19).

    Returns
    -------
    SilResult
    """
    params = Params() if params is None else params
    omega_d = params.config.omega_d if omega_d is None else omega_d
    disturbance = params.scenario.disturbance if disturbance is None else disturbance
    duration = params.scenario.duration if duration is None else duration
    rate_hz = params.config.rate_hz if rate_hz is None else rate_hz
    ref_traj = simulate(controller=controller, disturbance=disturbance, duration=duration,
                        rate_hz=rate_hz, omega_d=omega_d, params=params)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(export_dir) if export_dir is not None else Path(tmp)
        exp = export_c(out, controller=controller, precision=precision, omega_d=omega_d,
                       params=params, vectors=False)
        ctrl = CController(exp)
    ctrl.params.h = 1.0 / rate_hz
    scenario = replace(params.scenario, disturbance=disturbance)
    lagged = params.vehicle.motor_tau > 0
    if lagged:    # the motors lag the command (Vehicle.motor_tau), from the hover speed
        lag_step = NativeFunction(lagged_plant_step_function(disturbance != NO_DISTURBANCE),
                                  flags=COMPILE_FLAGS)
        w_motor = {"c": np.full(layout.NU, params.vehicle.hover_rotor_speed)}
        w_motor["py"] = w_motor["c"].copy()

        def plant(x, w, t, h, thp, who="c"):
            x_next, w_end = lag_step(x, w_motor[who], w, t, h, thp)
            w_motor[who] = np.asarray(w_end, dtype=float).reshape(-1)
            return (x_next,)
    else:
        plant = NativeFunction(plant_step_function("rk4", 1, None, disturbance != NO_DISTURBANCE),
                               flags=COMPILE_FLAGS)
    thp = plant_theta(params.vehicle, scenario)
    n = ref_traj.t.size
    h = 1.0 / rate_hz
    X = np.empty((n, layout.NX))
    W = np.empty((n, layout.NU))
    rc = np.empty(n, dtype=int)
    x = scenario.initial_state()
    refs = ref_traj.ref
    for k in range(n):
        X[k] = x
        rc[k], w_out = ctrl.step(x, refs[k])
        W[k, list(exp.motor_map)] = w_out        # the export's motor order -> quadsym's
        x = plant(x, W[k], k * h, h, thp)[0].reshape(-1)
    XS = None
    if same_loop:
        py = quadsym.Controller(controller, omega_d=omega_d, params=replace(
            params, config=replace(params.config, rate_hz=float(rate_hz))))
        XS = np.empty_like(X)
        x = scenario.initial_state()
        for k in range(n):
            XS[k] = x
            x = plant(x, py.step(x, refs[k]), k * h, h, thp,
                      **({"who": "py"} if lagged else {}))[0].reshape(-1)
    return SilResult(ref_traj.t, X, W, rc, ref_traj, precision, XS)


def check_csv_destination(path):
    """Raise quadsym.outputs.OutputError (exit 2) unless ``path`` can be written: call it
    before :func:`sil`, so a bad ``--out`` is found before the work.

    Parameters
    ----------
    path : str or path
        The CSV file :func:`write_csv` will write.

    Returns
    -------
    pathlib.Path
        ``path`` made absolute (``~`` expanded).

    Raises
    ------
    quadsym.outputs.OutputError
        ``path`` is a folder, its directory is missing or not writable, or the file is
        read-only.
    """
    return check_file_destination(path)


def write_csv(res, path):
    """Write both trajectories of ``res`` (:data:`CSV_COLUMNS`) to ``path``, whole or not at all.

    The rows go to a temporary file beside ``path`` that replaces it only when complete
    (quadsym.outputs.atomic_file); an interrupt leaves an earlier file untouched.

    Parameters
    ----------
    res : SilResult
        The run to write: time (s), C and Python positions (m), C rotor speeds (rad/s)
        and return codes.
    path : str or path
        The CSV file (replaced when complete).

    Returns
    -------
    str or path
        ``path``.
    """
    data = np.column_stack([res.t, res.x[:, :3], res.reference.p, res.w, res.rc])
    with atomic_file(path) as tmp:
        np.savetxt(tmp, data, delimiter=",", header=",".join(CSV_COLUMNS), comments="",
                   fmt="%.12g")
    return path
