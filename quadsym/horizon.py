"""The closed loop over a horizon: one period as a CasADi Function, and its compiled run.

:func:`closed_loop_step` is one sample of the sampled-data loop (controller at t_k, ZOH,
one plant period; :func:`quadsym.closed_loop.closed_loop_period`) split at the
parameters.  :func:`horizon_function` runs it over n samples:

* compiled (the default, RK4): CasADi's generated C of the one step, called from a C loop
  over the samples (:data:`DRIVER`).  The shared object depends only on the structure
  (exponents, Omega_d mode, attitude law, ... :func:`horizon_key`), not on n, so one build
  serves every duration and rate, and a cached build costs a load: the CasADi graph is made
  only on a miss.  The loop calls the same generated step function as CasADi's
  ``mapaccum`` does, so the results are the same, bit for bit
  (tests/test_horizon.py checks it against ``mapaccum`` compiled);
* otherwise: the step ``mapaccum``-ed over n samples in CasADi's virtual machine.

Time k h: the controller sees x_k, commands w_k, held for [k h, (k+1) h).
"""
import ctypes
import threading
from functools import lru_cache

import casadi as ca
import numpy as np

from . import layout
from . import native
from .closed_loop import closed_loop_period
from .controller import (DEFAULT_BACKWARD_START, DEFAULT_ROTOR_LIMITS, controller_function,
                         hoist_parameters)
from .params import ControllerConfig
from .theta import CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES

COMPILE_FLAGS = ("-O3", "-fno-math-errno", "-fno-semantic-interposition")
#: Unrolled iterations per level of CasADi's mapaccum tower (the virtual-machine path).
MAPACCUM_BASE = 40
#: The modules whose code shapes the compiled closed loop (their source is part of the
#: cache key: an edit of any of them rebuilds; an edit elsewhere, e.g. a report or
#: simulate(), does not).  tests/test_native_cache.py checks that building the loop loads
#: no other quadsym module.
BUILDER_MODULES = ("quadsym.layout", "quadsym.params", "quadsym.theta", "quadsym.validation",
                   "quadsym.powers", "quadsym.quaternion", "quadsym.model",
                   "quadsym.position_control", "quadsym.desired_attitude",
                   "quadsym.attitude_control", "quadsym.attitude_law", "quadsym.omega_d",
                   "quadsym.controller", "quadsym.integrators", "quadsym.closed_loop",
                   "quadsym.horizon", "quadsym.native")
#: Outputs per sample: the rotor command and the diagnostics, y = [w; aux].
NY = layout.NU + layout.NAUX

#: The C loop around CasADi's ``cl_step(arg, res, iw, w, mem)``: x and the controller
#: memory are carried from sample to sample; the memory history is not kept (two slots
#: at the end of the work vector ``w``, after the step's own ``CL_SZ_W`` entries).
DRIVER = r"""
/* ---- quadsym horizon driver (quadsym/horizon.py) ---- */
CASADI_SYMBOL_EXPORT int quadsym_horizon(long long n, const casadi_real* x0,
    const casadi_real* m0, const casadi_real* t, const casadi_real* ref,
    const casadi_real* phi, casadi_real* X, casadi_real* Y, casadi_int* iw, casadi_real* w) {
  const casadi_real* arg[CL_SZ_ARG];
  casadi_real* res[CL_SZ_RES];
  casadi_real* slots = w + CL_SZ_W;
  const casadi_real* x = x0;
  const casadi_real* m = m0;
  long long k;
  for (k = 0; k < n; ++k) {
    casadi_real* m_next = slots + (k & 1) * CL_NMEM;
    arg[0] = x; arg[1] = m; arg[2] = t + k; arg[3] = ref + CL_NREF * k; arg[4] = phi;
    res[0] = X + CL_NX * k; res[1] = m_next; res[2] = Y + CL_NY * k;
    if (cl_step(arg, res, iw, w, 0)) return 1;
    x = res[0];
    m = m_next;
  }
  return 0;
}
"""


@lru_cache(maxsize=None)
def closed_loop_step(exponents, omega_d_mode, exact_floor, integrator, substeps, h_cvodes,
                     with_disturbance=True, attitude_law=ControllerConfig.attitude_law, hysteresis_band=None,
                     rotor_limits=DEFAULT_ROTOR_LIMITS, backward_start=DEFAULT_BACKWARD_START,
                     motor_lag=False):
    """``(cl_step, cl_params)``: one closed-loop period split at the parameters.

    ``cl_params(theta_c, theta_p) -> phi`` holds every parameter-only subexpression of the
    controller and the plant period (:func:`quadsym.controller.hoist_parameters`);
    ``cl_step(x, mem, t, ref, phi) -> (x_next, mem_next, y)``, y = [w; aux], the rest,
    so a run evaluates cos(psi_d/2), beta_1^(1/r_2), J^-1 ... once, not every sample.
    (With CVODES the plant is an MX integrator: phi is then just [theta_c; theta_p].)
    ``attitude_law``, ``hysteresis_band``, ``rotor_limits``, ``backward_start``: see
    :func:`quadsym.controller.controller_function`.

    Parameters
    ----------
    exponents : tuple of float
        (alpha_1, alpha_2, r_2, r_3) of eqs. (16) and (32), dimensionless (structural).
    omega_d_mode : str
        How Omega_d and its derivative are obtained, one of ``OMEGA_D_MODES``
        (:mod:`quadsym.omega_d`).
    exact_floor : float
        Floor on ``abs(x)`` inside sig^a where its derivative is taken (Omega_d modes
        ``"exact"``, ``"plant"``), m or m/s.
    integrator : {"rk4", "cvodes"}
        Plant integrator (:func:`quadsym.integrators.plant_step_function`).
    substeps : int
        RK4 steps per controller period (>= 1).
    h_cvodes : float, optional
        Controller period fixed in the CVODES integrator, s (``"cvodes"`` only).
    with_disturbance : bool
        Include the section 4.2 disturbance terms in the plant.
    attitude_law : {"paper", "hybrid"}
        Quaternion error fed to eq. (32) (:mod:`quadsym.attitude_law`).
    hysteresis_band : float, optional
        Hysteresis half-width delta of the hybrid law, dimensionless, in (0, 1); None for
        the ``ControllerConfig`` default.
    rotor_limits : {"clipped", "ideal"}
        Rotor speeds clipped to [omega_min, omega_max], or ideal signed actuators.
    backward_start : {"hold", "zero_prev"}
        First samples of the backward-difference Omega_d (``ControllerConfig.backward_start``).
    motor_lag : bool
        Fly the first-order rotor lag of ``Vehicle.motor_tau`` (theta_p's ``motor_tau``):
        the motor speeds are 4 more states after the 13 of the plant (rk4 only).

    Returns
    -------
    cl_step : casadi.Function
        ``(x, mem, t, ref, phi) -> (x_next, mem_next, y)``: one period (t in s, ref in m;
        y = [w (rad/s); aux]).
    cl_params : casadi.Function
        ``(theta_c, theta_p) -> phi``: the parameter-only subexpressions.
    """
    ctrl = controller_function(exponents, omega_d_mode, exact_floor, attitude_law=attitude_law,
                               rotor_limits=rotor_limits, backward_start=backward_start,
                               **({} if hysteresis_band is None else {"hysteresis_band": hysteresis_band}))
    if motor_lag and integrator != "rk4":
        raise ValueError(f"integrator = {integrator!r}: the motor lag needs 'rk4'")
    Sym = ca.SX if integrator == "rk4" else ca.MX
    x = Sym.sym("x", layout.NX + (layout.NU if motor_lag else 0))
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
    lag = None
    if motor_lag:    # x = [plant state; motor speeds], d w/dt = (w_cmd - w)/motor_tau
        h = thc_in[CONTROLLER_THETA_NAMES.index("h")]
        tau_m = thp_in[PLANT_THETA_NAMES.index("motor_tau")]
        lag = (1.0, ca.exp(-h / (2 * tau_m)), ca.exp(-h / tau_m), x[layout.NX:])
    cl = closed_loop_period(ctrl, x[:layout.NX], ref, mem, thc_in, thp_in, t, integrator,
                            substeps, h_cvodes, with_disturbance, lag=lag,
                            reversible=rotor_limits == "ideal")
    x_next = ca.vertcat(cl.x_next, cl.w_end) if motor_lag else cl.x_next
    outs = [x_next, cl.mem_next, ca.vertcat(cl.w_cmd, cl.aux)]
    if Sym is ca.SX:
        # common subexpressions across the four RK4 stages and the controller, then the
        # parameter-only ones out of the sample loop
        phi, phi_expr, outs = hoist_parameters(outs, ca.vertcat(thc, thp))
    cl_params = ca.Function("cl_params", [thc, thp], [phi_expr], ["theta_c", "theta_p"], ["phi"])
    cl_step = ca.Function("cl_step", [x, mem, t, ref, phi], outs,
                          ["x", "mem", "t", "ref", "phi"], ["x_next", "mem_next", "y"])
    return cl_step, cl_params



def horizon_key(exponents, omega_d_mode, exact_floor, integrator="rk4", substeps=1,
                with_disturbance=True, attitude_law=ControllerConfig.attitude_law,
                hysteresis_band=None, rotor_limits=DEFAULT_ROTOR_LIMITS,
                backward_start=DEFAULT_BACKWARD_START, motor_lag=False):
    """What determines the generated code of a compiled horizon (the cache key of its
    build); the number of samples is an argument of the compiled loop, not part of it.

    Parameters
    ----------
    exponents : tuple of float
        (alpha_1, alpha_2, r_2, r_3) of eqs. (16) and (32), dimensionless (structural).
    omega_d_mode : str
        How Omega_d and its derivative are obtained, one of ``OMEGA_D_MODES``
        (:mod:`quadsym.omega_d`).
    exact_floor : float
        Floor on ``abs(x)`` inside sig^a where its derivative is taken (Omega_d modes
        ``"exact"``, ``"plant"``), m or m/s.
    integrator : {"rk4", "cvodes"}
        Plant integrator (:func:`quadsym.integrators.plant_step_function`).
    substeps : int
        RK4 steps per controller period (>= 1).
    with_disturbance : bool
        Include the section 4.2 disturbance terms in the plant.
    attitude_law : {"paper", "hybrid"}
        Quaternion error fed to eq. (32) (:mod:`quadsym.attitude_law`).
    hysteresis_band : float, optional
        Hysteresis half-width delta of the hybrid law, dimensionless, in (0, 1); None for
        the ``ControllerConfig`` default.
    rotor_limits : {"clipped", "ideal"}
        Rotor speeds clipped to [omega_min, omega_max], or ideal signed actuators.
    backward_start : {"hold", "zero_prev"}
        First samples of the backward-difference Omega_d (``ControllerConfig.backward_start``).
    motor_lag : bool
        Fly the first-order rotor lag of ``Vehicle.motor_tau`` (theta_p's ``motor_tau``):
        the motor speeds are 4 more states after the 13 of the plant (rk4 only).

    Returns
    -------
    dict
        JSON-serialisable cache key (the structure and the builder modules' source version).
    """
    return dict(kind="closed_loop_horizon", exponents=list(exponents),
                omega_d=omega_d_mode, exact_floor=float(exact_floor), integrator=integrator,
                substeps=int(substeps), with_disturbance=bool(with_disturbance),
                attitude_law=attitude_law,
                hysteresis_band=None if hysteresis_band is None else float(hysteresis_band),
                rotor_limits=rotor_limits, backward_start=backward_start,
                **({"motor_lag": True} if motor_lag else {}),
                builders=native.source_version(*BUILDER_MODULES))


def horizon_job(exponents, omega_d_mode, exact_floor, integrator="rk4", substeps=1,
                with_disturbance=True, attitude_law=ControllerConfig.attitude_law,
                hysteresis_band=None, rotor_limits=DEFAULT_ROTOR_LIMITS,
                backward_start=DEFAULT_BACKWARD_START, motor_lag=False):
    """The :func:`quadsym.native.build` job of a compiled horizon; the step's graph and its
    C are made only if the build is not cached.

    Parameters
    ----------
    exponents : tuple of float
        (alpha_1, alpha_2, r_2, r_3) of eqs. (16) and (32), dimensionless (structural).
    omega_d_mode : str
        How Omega_d and its derivative are obtained, one of ``OMEGA_D_MODES``
        (:mod:`quadsym.omega_d`).
    exact_floor : float
        Floor on ``abs(x)`` inside sig^a where its derivative is taken (Omega_d modes
        ``"exact"``, ``"plant"``), m or m/s.
    integrator : {"rk4", "cvodes"}
        Plant integrator (:func:`quadsym.integrators.plant_step_function`).
    substeps : int
        RK4 steps per controller period (>= 1).
    with_disturbance : bool
        Include the section 4.2 disturbance terms in the plant.
    attitude_law : {"paper", "hybrid"}
        Quaternion error fed to eq. (32) (:mod:`quadsym.attitude_law`).
    hysteresis_band : float, optional
        Hysteresis half-width delta of the hybrid law, dimensionless, in (0, 1); None for
        the ``ControllerConfig`` default.
    rotor_limits : {"clipped", "ideal"}
        Rotor speeds clipped to [omega_min, omega_max], or ideal signed actuators.
    backward_start : {"hold", "zero_prev"}
        First samples of the backward-difference Omega_d (``ControllerConfig.backward_start``).
    motor_lag : bool
        Fly the first-order rotor lag of ``Vehicle.motor_tau`` (theta_p's ``motor_tau``):
        the motor speeds are 4 more states after the 13 of the plant (rk4 only).

    Returns
    -------
    dict
        Keyword arguments of :func:`quadsym.native.build` (see :func:`loop_job`).

    Raises
    ------
    ValueError
        If ``integrator`` is not ``"rk4"``.
    """
    if integrator != "rk4":
        raise ValueError(f"integrator = {integrator!r}: only 'rk4' horizons are compiled")
    key = horizon_key(exponents, omega_d_mode, exact_floor, integrator, substeps,
                      with_disturbance, attitude_law, hysteresis_band, rotor_limits,
                      backward_start, motor_lag)

    def step():
        return closed_loop_step(exponents, omega_d_mode, exact_floor, integrator, substeps,
                                None, with_disturbance, attitude_law, hysteresis_band,
                                rotor_limits, backward_start, motor_lag)[0]

    return loop_job("horizon", key, step)


def loop_job(stem, key, step):
    """The :func:`quadsym.native.build` job of :data:`DRIVER` around ``step()``, a CasADi
    Function ``cl_step(x, mem, t, seq_k, phi) -> (x_next, mem_next, y_k)`` (made only on a
    miss); the widths of ``seq_k`` (per-sample input) and ``y_k`` are the step's own.

    Parameters
    ----------
    stem : str
        File-name stem of the shared object in the build cache.
    key : dict
        Cache key of the build (e.g. :func:`horizon_key`).
    step : callable
        ``step()`` -> the CasADi step Function wrapped by the C loop (called only on a miss).

    Returns
    -------
    dict
        Keyword arguments of :func:`quadsym.native.build`: ``stem``, ``key``, ``source``,
        ``flags`` and ``meta``.
    """
    def source():
        f = step()
        sizes = dict(CL_SZ_ARG=f.sz_arg(), CL_SZ_RES=f.sz_res(), CL_SZ_W=f.sz_w(),
                     CL_NX=f.size1_in(0), CL_NMEM=layout.NMEM, CL_NREF=f.size1_in(3),
                     CL_NY=f.size1_out(2))
        defs = "".join(f"#define {k} {v}\n" for k, v in sizes.items())
        return native.casadi_source(f) + "\n" + defs + DRIVER

    def meta():
        f = step()
        return {"sizes": dict(sz_w=f.sz_w(), sz_iw=f.sz_iw(), n_phi=f.size1_in(4), n_x=f.size1_in(0),
                              n_seq=f.size1_in(3), n_y=f.size1_out(2))}
    return dict(stem=stem, key=key, source=source, flags=COMPILE_FLAGS, meta=meta)


class CompiledHorizon:
    """The compiled loop of a :func:`horizon_job` build, called through ctypes on numpy
    buffers (work vectors preallocated once per calling thread, so threads may share it).

    Parameters
    ----------
    build : quadsym.native.Build
        A build of :func:`horizon_job` or :func:`loop_job` (its path, its ``meta["sizes"]``).
    """

    def __init__(self, build):
        self.path = str(build.path)
        sizes = build.meta["sizes"]
        self._sz_w, self._sz_iw, self.n_phi = sizes["sz_w"], sizes["sz_iw"], sizes["n_phi"]
        self.n_seq, self.n_y = sizes["n_seq"], sizes["n_y"]
        self.n_x = sizes.get("n_x", layout.NX)
        self._lib = build.load()
        self._fn = self._lib.quadsym_horizon
        self._fn.restype = ctypes.c_int
        self._fn.argtypes = [ctypes.c_longlong] + [ctypes.c_void_p] * 9
        self._local = threading.local()

    def __call__(self, x0, mem0, t, ref, phi, X, Y):
        """Run ``n = len(t)`` samples from (x0, mem0): X (n, NX) <- x_1 .. x_n,
        Y (n, n_y) <- y_0 .. y_(n-1), with ``ref`` (n, n_seq) the per-sample input (the
        reference, for :func:`closed_loop_step`); every array float64 and C-contiguous."""
        n = t.shape[0]
        arrays = dict(x0=(x0, (self.n_x,)), mem0=(mem0, (layout.NMEM,)), t=(t, (n,)),
                      ref=(ref, (n, self.n_seq)), phi=(phi, (self.n_phi,)),
                      X=(X, (n, self.n_x)), Y=(Y, (n, self.n_y)))
        for name, (a, shape) in arrays.items():
            if not (isinstance(a, np.ndarray) and a.dtype == np.float64 and a.shape == shape
                    and a.flags.c_contiguous):
                raise ValueError(f"{name} must be a C-contiguous float64 array of shape {shape}")
        loc = self._local
        if not hasattr(loc, "w"):
            loc.w = np.zeros(self._sz_w + 2 * layout.NMEM)
            loc.iw = np.zeros(max(1, self._sz_iw), dtype=np.int64)
        flag = self._fn(n, x0.ctypes.data, mem0.ctypes.data, t.ctypes.data, ref.ctypes.data,
                        phi.ctypes.data, X.ctypes.data, Y.ctypes.data, loc.iw.ctypes.data,
                        loc.w.ctypes.data)
        if flag != 0:
            raise RuntimeError(f"quadsym_horizon returned {flag}")


def horizon_function(n, exponents, omega_d_mode, exact_floor, integrator="rk4", substeps=1,
                     h_cvodes=None, compiled=True, with_disturbance=True,
                     attitude_law=ControllerConfig.attitude_law, hysteresis_band=None,
                     rotor_limits=DEFAULT_ROTOR_LIMITS, backward_start=DEFAULT_BACKWARD_START,
                     motor_lag=False):
    """The closed loop over ``n`` samples.

    Returns ``run(x0, mem0, t (n,), ref (n, 3), theta_c, theta_p, X) -> Y`` that writes
    X (n, 13) = x_1 .. x_n (n, 17 with ``motor_lag``: the motor speeds last) into the given array and returns Y (n, 4 + NAUX); the memory
    history is not kept.  The parameter-only part ``phi`` is evaluated once per run.
    Compiled (RK4): :class:`CompiledHorizon`, built only if the cache (keyed on
    :func:`horizon_key`) does not hold it, and loaded once per structure whatever ``n``;
    otherwise CasADi's virtual machine evaluates the step ``mapaccum``-ed over the horizon.

    Parameters
    ----------
    n : int
        Number of samples of the horizon (used by the virtual-machine path only).
    exponents : tuple of float
        (alpha_1, alpha_2, r_2, r_3) of eqs. (16) and (32), dimensionless (structural).
    omega_d_mode : str
        How Omega_d and its derivative are obtained, one of ``OMEGA_D_MODES``
        (:mod:`quadsym.omega_d`).
    exact_floor : float
        Floor on ``abs(x)`` inside sig^a where its derivative is taken (Omega_d modes
        ``"exact"``, ``"plant"``), m or m/s.
    integrator : {"rk4", "cvodes"}
        Plant integrator (:func:`quadsym.integrators.plant_step_function`).
    substeps : int
        RK4 steps per controller period (>= 1).
    h_cvodes : float, optional
        Controller period fixed in the CVODES integrator, s (``"cvodes"`` only).
    compiled : bool
        Use the compiled C loop (RK4 only; needs a C compiler).
    with_disturbance : bool
        Include the section 4.2 disturbance terms in the plant.
    attitude_law : {"paper", "hybrid"}
        Quaternion error fed to eq. (32) (:mod:`quadsym.attitude_law`).
    hysteresis_band : float, optional
        Hysteresis half-width delta of the hybrid law, dimensionless, in (0, 1); None for
        the ``ControllerConfig`` default.
    rotor_limits : {"clipped", "ideal"}
        Rotor speeds clipped to [omega_min, omega_max], or ideal signed actuators.
    backward_start : {"hold", "zero_prev"}
        First samples of the backward-difference Omega_d (``ControllerConfig.backward_start``).
    motor_lag : bool
        Fly the first-order rotor lag of ``Vehicle.motor_tau`` (theta_p's ``motor_tau``):
        the motor speeds are 4 more states after the 13 of the plant (rk4 only).

    Returns
    -------
    callable
        ``run(x0, mem0, t, ref, theta_c, theta_p, X) -> Y`` (t in s, ref in m; X the states,
        Y the rotor commands in rad/s and diagnostics per sample).
    """
    structure = (exponents, omega_d_mode, exact_floor, integrator, substeps, h_cvodes,
                 with_disturbance, attitude_law, hysteresis_band, rotor_limits, backward_start,
                 motor_lag)
    if compiled and integrator == "rk4":
        return _compiled_run(*structure)
    return _vm_run(n, *structure)


@lru_cache(maxsize=64)
def _compiled_run(exponents, omega_d_mode, exact_floor, integrator, substeps, h_cvodes,
                  with_disturbance, attitude_law, hysteresis_band, rotor_limits, backward_start,
                  motor_lag):
    b = native.build(**horizon_job(exponents, omega_d_mode, exact_floor, integrator,
                                   substeps, with_disturbance, attitude_law,
                                   hysteresis_band, rotor_limits, backward_start, motor_lag))
    loop = CompiledHorizon(b)
    _, params = closed_loop_step(exponents, omega_d_mode, exact_floor, integrator, substeps,
                                 h_cvodes, with_disturbance, attitude_law, hysteresis_band,
                                 rotor_limits, backward_start, motor_lag)

    def run(x0, mem0, t, ref, thc, thp, X):
        phi = np.ascontiguousarray(np.array(params(thc, thp), dtype=float).reshape(-1))
        Y = np.empty((t.shape[0], loop.n_y))
        loop(np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(mem0, dtype=float),
             np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(ref, dtype=float),
             phi, X, Y)
        return Y
    return run


@lru_cache(maxsize=16)
def _vm_run(n, exponents, omega_d_mode, exact_floor, integrator, substeps, h_cvodes,
            with_disturbance, attitude_law, hysteresis_band, rotor_limits, backward_start,
            motor_lag):
    step, params = closed_loop_step(exponents, omega_d_mode, exact_floor, integrator, substeps,
                                    h_cvodes, with_disturbance, attitude_law, hysteresis_band,
                                    rotor_limits, backward_start, motor_lag)
    F = step.mapaccum("closed_loop", n, [0, 1], [0, 1], {"base": MAPACCUM_BASE})

    def run(x0, mem0, t, ref, thc, thp, X):
        Xc, _, Y = F(x0, mem0, t[None, :], ref.T, params(thc, thp))
        X[:] = np.array(Xc).T
        return np.array(Y).T
    return run
