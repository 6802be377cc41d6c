"""The closed loop over a horizon: one period as a CasADi Function, and its compiled run.

:func:`closed_loop_step` is one sample of the sampled-data loop (controller at t_k, ZOH,
one plant period; :func:`quadsym.closed_loop.closed_loop_period`) split at the
parameters.  :func:`horizon_function` runs it over n samples:

* compiled (the default, RK4): CasADi's generated C of the one step, called from a C loop
  over the samples (:data:`quadsym.native_loop.DRIVER`).  The shared object depends only
  on the structure (exponents, Omega_d mode, attitude law, ... :func:`horizon_key`), not
  on n, so one build serves every duration and rate, and a cached build costs a load: the
  CasADi graph is made only on a miss.  The loop calls the same generated step function as CasADi's
  ``mapaccum`` does, so the results are the same, bit for bit
  (tests/test_horizon.py checks it against ``mapaccum`` compiled);
* otherwise: the step ``mapaccum``-ed over n samples in CasADi's virtual machine.

Time k h: the controller sees x_k, commands w_k, held for [k h, (k+1) h).
"""
from functools import lru_cache

import casadi as ca
import numpy as np

from . import layout
from . import native, toolchain
from .closed_loop import closed_loop_period, lag_factors
from .controller import controller_function, hoist_parameters
from .native_loop import CompiledHorizon, loop_job
from .structure import BUILDER_MODULES, as_structure
from .theta import CONTROLLER_THETA_NAMES, PLANT_THETA_NAMES

COMPILE_FLAGS = toolchain.PROFILES["loop"]
#: Unrolled iterations per level of CasADi's mapaccum tower (the virtual-machine path).
MAPACCUM_BASE = 40
#: Outputs per sample: the rotor command and the diagnostics, y = [w; aux].
NY = layout.NU + layout.NAUX

def closed_loop_step(structure, h_cvodes=None):
    """``(cl_step, cl_params)``: one closed-loop period split at the parameters.

    ``cl_params(theta_c, theta_p) -> phi`` holds every parameter-only subexpression of the
    controller and the plant period (:func:`quadsym.controller.hoist_parameters`);
    ``cl_step(x, mem, t, ref, phi) -> (x_next, mem_next, y)``, y = [w; aux], the rest,
    so a run evaluates cos(psi_d/2), beta_1^(1/r_2), J^-1 ... once, not every sample.
    (With CVODES the plant is an MX integrator: phi is then just [theta_c; theta_p].)
    With ``structure.motor_lag`` x has 17 entries: the plant's 13, then the motor speeds.

    Parameters
    ----------
    structure : quadsym.structure.LoopStructure
        The structure of the loop (controller, integrator, substeps, disturbance, lag).
    h_cvodes : float, optional
        Controller period fixed in the CVODES integrator, s (``"cvodes"`` only).

    Returns
    -------
    cl_step : casadi.Function
        ``(x, mem, t, ref, phi) -> (x_next, mem_next, y)``: one period (t in s, ref in m;
        y = [w (rad/s); aux]).
    cl_params : casadi.Function
        ``(theta_c, theta_p) -> phi``: the parameter-only subexpressions.
    """
    return _closed_loop_step(as_structure(structure), h_cvodes)


@lru_cache(maxsize=None)
def _closed_loop_step(st, h_cvodes):
    ctrl = controller_function(st)
    Sym = ca.SX if st.integrator == "rk4" else ca.MX
    x = Sym.sym("x", layout.NX + (layout.NU if st.motor_lag else 0))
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
    if st.motor_lag:    # x = [plant state; motor speeds], d w/dt = (w_cmd - w)/motor_tau
        h = thc_in[CONTROLLER_THETA_NAMES.index("h")]
        tau_m = thp_in[PLANT_THETA_NAMES.index("motor_tau")]
        lag = (1.0, *lag_factors(h, tau_m), x[layout.NX:])
    cl = closed_loop_period(ctrl, x[:layout.NX], ref, mem, thc_in, thp_in, t, st.integrator,
                            st.substeps, h_cvodes, st.disturbance, lag=lag,
                            reversible=st.rotor_limits == "ideal")
    x_next = ca.vertcat(cl.x_next, cl.w_end) if st.motor_lag else cl.x_next
    outs = [x_next, cl.mem_next, ca.vertcat(cl.w_cmd, cl.aux)]
    if Sym is ca.SX:
        # common subexpressions across the four RK4 stages and the controller, then the
        # parameter-only ones out of the sample loop
        phi, phi_expr, outs = hoist_parameters(outs, ca.vertcat(thc, thp))
    cl_params = ca.Function("cl_params", [thc, thp], [phi_expr], ["theta_c", "theta_p"], ["phi"])
    cl_step = ca.Function("cl_step", [x, mem, t, ref, phi], outs,
                          ["x", "mem", "t", "ref", "phi"], ["x_next", "mem_next", "y"])
    return cl_step, cl_params


def horizon_key(structure):
    """What determines the generated code of a compiled horizon (the cache key of its
    build); the number of samples is an argument of the compiled loop, not part of it.

    Parameters
    ----------
    structure : quadsym.structure.LoopStructure
        The structure of the loop.

    Returns
    -------
    dict
        JSON-serialisable cache key (the structure and the builder modules' source version).
    """
    return dict(kind="closed_loop_horizon", structure=as_structure(structure).to_dict(),
                builders=toolchain.source_version(*BUILDER_MODULES))


def horizon_job(structure):
    """The :func:`quadsym.native.build` job of a compiled horizon; the step's graph and its
    C are made only if the build is not cached.

    Parameters
    ----------
    structure : quadsym.structure.LoopStructure or dict
        The structure of the loop (or its :meth:`~quadsym.structure.LoopStructure.to_dict`,
        as a parallel build passes it).

    Returns
    -------
    dict
        Keyword arguments of :func:`quadsym.native.build` (see
        :func:`quadsym.native_loop.loop_job`).

    Raises
    ------
    ValueError
        If the structure's integrator is not ``"rk4"``.
    """
    st = as_structure(structure)
    if st.integrator != "rk4":
        raise ValueError(f"integrator = {st.integrator!r}: only 'rk4' horizons are compiled")

    def step():
        return closed_loop_step(st)[0]
    return loop_job("horizon", horizon_key(st), step)


def horizon_function(n, structure, compiled=True, h_cvodes=None):
    """The closed loop over ``n`` samples.

    Returns ``run(x0, mem0, t (n,), ref (n, 3), theta_c, theta_p, X) -> Y`` that writes
    X (n, 13) = x_1 .. x_n (n, 17 with ``structure.motor_lag``: the motor speeds last) into
    the given array and returns Y (n, 4 + NAUX); the memory history is not kept.  The
    parameter-only part ``phi`` is evaluated once per run.  Compiled (RK4):
    :class:`quadsym.native_loop.CompiledHorizon`, built only if the cache (keyed on :func:`horizon_key`) does
    not hold it, and loaded once per structure whatever ``n``; otherwise CasADi's virtual
    machine evaluates the step ``mapaccum``-ed over the horizon.

    Parameters
    ----------
    n : int
        Number of samples of the horizon (used by the virtual-machine path only).
    structure : quadsym.structure.LoopStructure
        The structure of the loop.
    compiled : bool
        Use the compiled C loop (RK4 only; needs a C compiler).
    h_cvodes : float, optional
        Controller period fixed in the CVODES integrator, s (``"cvodes"`` only).

    Returns
    -------
    callable
        ``run(x0, mem0, t, ref, theta_c, theta_p, X) -> Y`` (t in s, ref in m; X the states,
        Y the rotor commands in rad/s and diagnostics per sample).
    """
    st = as_structure(structure)
    if compiled and st.integrator == "rk4":
        return _compiled_run(st)
    return _vm_run(n, st, h_cvodes)


@lru_cache(maxsize=64)
def _compiled_run(st):
    b = native.build(**horizon_job(st))
    loop = CompiledHorizon(b)
    _, params = closed_loop_step(st)

    def run(x0, mem0, t, ref, thc, thp, X):
        phi = np.ascontiguousarray(np.array(params(thc, thp), dtype=float).reshape(-1))
        Y = np.empty((t.shape[0], loop.n_y))
        loop(np.ascontiguousarray(x0, dtype=float), np.ascontiguousarray(mem0, dtype=float),
             np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(ref, dtype=float),
             phi, X, Y)
        return Y
    return run


@lru_cache(maxsize=16)
def _vm_run(n, st, h_cvodes):
    step, params = closed_loop_step(st, h_cvodes)
    F = step.mapaccum("closed_loop", n, [0, 1], [0, 1], {"base": MAPACCUM_BASE})

    def run(x0, mem0, t, ref, thc, thp, X):
        Xc, _, Y = F(x0, mem0, t[None, :], ref.T, params(thc, thp))
        X[:] = np.array(Xc).T
        return np.array(Y).T
    return run
