"""Where the Lyapunov inequalities are checked: sampled states, simulated trajectories, IPOPT.

Each check evaluates a residual (<= 0 means the inequality holds; see
:func:`quadsym_analysis.attitude_lyapunov.check_expressions` and
:func:`quadsym_analysis.position_lyapunov.check_expressions`) at many states and summarises it
with :func:`summarise`: points, fraction that holds, worst state and value.

* :func:`sample_attitude`: e uniform on the unit sphere S^3 (normalised Gaussians),
  Omega_e uniform in the box [-omega_box, omega_box]^3 (rad/s).
* :func:`sample_position`: (e, de) uniform in [-e_box, e_box] x [-de_box, de_box] (m, m/s).
* :func:`trajectory_states`: (e, Omega_e) and per-axis (e, de) along a closed-loop run of
  :func:`quadsym.simulation.simulate`.
* :func:`falsify`: maximise a residual with IPOPT from many starts (CasADi ``nlpsol``).
"""
import casadi as ca
import numpy as np

from quadsym.attitude_control import angular_velocity_error

from . import attitude_lyapunov as al
from .settings import LyapunovSettings

#: A residual <= TOLERANCE counts as "holds".  It absorbs rounding and the quadrature
#: error of V2 (< 1e-4 relative) at states where an inequality is tight (e.g. (51) holds
#: with equality at e0 = 0, xi = 0, where IPOPT finds residuals of 2e-8).
TOLERANCE = 1e-6


def unit_quaternions(n, rng):
    """n quaternions uniform on S^3 (normalised standard Gaussians).

    Parameters
    ----------
    n : int
        Number of quaternions.
    rng : numpy.random.Generator
        Random generator.

    Returns
    -------
    numpy.ndarray
        (n, 4) unit quaternions.
    """
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def sample_attitude(n, rng, omega_box=LyapunovSettings.omega_box):
    """(n, 7) states (e, Omega_e): e uniform on S^3, Omega_e uniform in the box (rad/s).

    Parameters
    ----------
    n : int
        Number of states.
    rng : numpy.random.Generator
        Random generator.
    omega_box : float
        Half-width of the box of Omega_e (rad/s).

    Returns
    -------
    numpy.ndarray
        (n, 7) states (e0, e1, e2, e3, Omega_e1, Omega_e2, Omega_e3).
    """
    return np.hstack([unit_quaternions(n, rng), rng.uniform(-omega_box, omega_box, (n, 3))])


def sample_position(n, rng, e_box=LyapunovSettings.e_box, de_box=LyapunovSettings.de_box):
    """(n, 2) states (e, de) uniform in the box (m, m/s).

    Parameters
    ----------
    n : int
        Number of states.
    rng : numpy.random.Generator
        Random generator.
    e_box : float
        Half-width of the box of the position error e (m).
    de_box : float
        Half-width of the box of its rate de (m/s).

    Returns
    -------
    numpy.ndarray
        (n, 2) states (e, de).
    """
    return np.column_stack([rng.uniform(-e_box, e_box, n), rng.uniform(-de_box, de_box, n)])


_SIMD = {}


def _simd_caller(function):
    """The SIMD build of ``function`` (quadsym_analysis.simd_eval), or None where it is unavailable."""
    key = id(function)
    if key not in _SIMD:
        from quadsym.toolchain import CompileError
        from .simd_eval import isa, simd_function
        try:
            X, P = ca.SX.sym("X", function.size1_in(0)), ca.SX.sym("P", function.size1_in(1))
            single = ca.Function(function.name() + "_simd", [X, P], [ca.vertcat(*function(X, P))])
            _SIMD[key] = (function, simd_function(single) if isa() else None)
        except CompileError:
            _SIMD[key] = (function, None)
    return _SIMD[key][1]


def evaluate(function, X, P, chunk=200_000, backend="auto"):
    """Evaluate a checks Function on the rows of X; dict name -> (N,) arrays.

    ``backend``: "simd" (CasADi's generated C of one state in an ``omp simd`` loop, see
    :mod:`quadsym_analysis.simd_eval`; needs a C compiler and AVX2), "casadi" (``map`` in CasADi's
    virtual machine, 2 threads), or "auto" (simd when available).  The two agree to
    rounding (tested).

    Parameters
    ----------
    function : casadi.Function
        A checks Function with inputs (X, P) and scalar outputs, e.g.
        :func:`quadsym_analysis.attitude_lyapunov.check_function`.
    X : array_like
        States, one per row (N, nx) (units of the Function's state).
    P : array_like
        Parameter vector shared by all states.
    chunk : int
        States per ``map`` call of the CasADi backend.
    backend : {"auto", "simd", "casadi"}
        Evaluation backend.

    Returns
    -------
    dict
        Output name -> (N,) numpy array.

    Raises
    ------
    ValueError
        If ``backend`` is unknown.
    RuntimeError
        If ``backend="simd"`` and SIMD is not available.
    """
    X = np.atleast_2d(np.asarray(X, float))
    if backend not in ("auto", "simd", "casadi"):
        raise ValueError(f"backend = {backend!r} must be 'auto', 'simd' or 'casadi'")
    if backend != "casadi" and function.n_in() == 2 and all(
            function.size1_out(i) == 1 and function.size2_out(i) == 1 for i in range(function.n_out())):
        call = _simd_caller(function)
        if call is not None:
            out = call(X, np.asarray(P, float).reshape(-1)) if X.shape[0] else np.zeros((0, function.n_out()))
            return {name: out[:, i].copy() for i, name in enumerate(function.name_out())}
        if backend == "simd":
            raise RuntimeError("the SIMD backend is not available on this machine")
    outs = {name: [] for name in function.name_out()}
    for i in range(0, X.shape[0], chunk):
        Xi = X[i:i + chunk]
        res = function.map(Xi.shape[0], "thread", 2)(Xi.T, P)
        for name, val in zip(function.name_out(), res):
            outs[name].append(np.array(val).reshape(-1))
    return {k: np.concatenate(v) if v else np.zeros(0) for k, v in outs.items()}


def summarise(residual, X, state_names, mask=None, tolerance=TOLERANCE):
    """Points, holds fraction, worst residual (state, value), count of non-finite values.

    Non-finite residuals (none are expected: the floored f* keeps AD bounded) are
    counted in ``non_finite`` and excluded from the other figures, never dropped silently.

    Parameters
    ----------
    residual : array_like
        Residual per state, (N,); <= ``tolerance`` means the inequality holds.
    X : numpy.ndarray
        The states, (N, nx).
    state_names : sequence of str
        Names of the state entries, for the worst state.
    mask : numpy.ndarray of bool or None
        Rows to keep; None keeps all.
    tolerance : float
        Residual up to which the inequality counts as holding (units of the residual).

    Returns
    -------
    dict
        ``points``, ``non_finite``, ``tolerance``, ``holds_fraction``, ``violations`` and
        ``worst`` (value and state).
    """
    residual = np.asarray(residual, float)
    if mask is not None:
        residual, X = residual[mask], X[mask]
    finite = np.isfinite(residual)
    r, Xf = residual[finite], X[finite]
    out = dict(points=int(r.size), non_finite=int((~finite).sum()), tolerance=tolerance)
    if r.size == 0:
        out.update(holds_fraction=None, violations=0, worst=None)
        return out
    k = int(np.argmax(r))
    out.update(
        holds_fraction=float(np.mean(r <= tolerance)),
        violations=int(np.sum(r > tolerance)),
        worst=dict(value=float(r[k]), state=dict(zip(state_names, map(float, Xf[k])))),
    )
    return out


def attitude_concentration(residual, X, P, r, tolerance=TOLERANCE):
    """Where violations of an attitude residual lie (dict of figures).

    Angle error = ``2 arccos|e0|`` (rad); the fractions of violations with e0 < 0, with
    ``|xi| < |e_v|`` (near the sliding manifold xi = 0), and the quartiles of ``|e_v|`` and
    ``|Omega_e|`` among the violations.

    Parameters
    ----------
    residual : numpy.ndarray
        Residual of an attitude inequality per state, (N,).
    X : numpy.ndarray
        Attitude states (N, 7): error quaternion and Omega_e (rad/s).
    P : array_like
        Parameter vector (beta_1 (1/s), beta_2, ...); only beta_1 is used.
    r : float
        Exponent r of Theorem 2, in (-1/2, 0] (dimensionless).
    tolerance : float
        Residual above which a state is a violation.

    Returns
    -------
    dict
        ``violations`` and, if any, the fractions and quartiles described above.
    """
    bad = np.isfinite(residual) & (residual > tolerance)
    n = int(bad.sum())
    if n == 0:
        return dict(violations=0)
    Xb = X[bad]
    ev, We = Xb[:, 1:4], Xb[:, 4:7]
    xi = al.xi_numpy(ev, We, P[0], r)
    q = lambda v: [float(x) for x in np.quantile(v, [0.25, 0.5, 0.75])]
    return dict(
        violations=n,
        fraction_e0_negative=float(np.mean(Xb[:, 0] < 0)),
        fraction_xi_smaller_than_ev=float(np.mean(np.linalg.norm(xi, axis=1) < np.linalg.norm(ev, axis=1))),
        ev_norm_quartiles=q(np.linalg.norm(ev, axis=1)),
        omega_e_norm_quartiles=q(np.linalg.norm(We, axis=1)),
        xi_norm_quartiles=q(np.linalg.norm(xi, axis=1)),
        angle_error_quartiles_rad=q(2 * np.arccos(np.clip(np.abs(Xb[:, 0]), 0, 1))),
    )


def trajectory_states(tr):
    """Attitude (N, 7) states (e, Omega_e) and position (N, 3, 2) states along a Trajectory.

    e is the quaternion error the controller used (aux e0..e3); Omega_e is
    :func:`quadsym.attitude_control.angular_velocity_error` of the body rate and the
    controller's Omega_d; position errors are e = x_d - x, de = -v per axis.

    Parameters
    ----------
    tr : quadsym.simulation.Trajectory
        A closed-loop run whose aux columns hold e0..e3 and Wd1..Wd3.

    Returns
    -------
    tuple of numpy.ndarray
        Attitude states (N, 7) (e, Omega_e in rad/s) and position states (N, 3, 2)
        (e in m, de in m/s per axis).
    """
    e = np.column_stack([tr.aux_column(f"e{i}") for i in range(4)])
    Wd = np.column_stack([tr.aux_column(f"Wd{i}") for i in range(1, 4)])
    es, Om, Wds = ca.SX.sym("e", 4), ca.SX.sym("Om", 3), ca.SX.sym("Wd", 3)
    f = ca.Function("omega_e", [es, Om, Wds], [angular_velocity_error(es, Om, Wds)])
    We = np.array(f.map(e.shape[0])(e.T, tr.omega.T, Wd.T)).T
    pos = np.stack([tr.ref - tr.p, -tr.v], axis=2)
    return np.hstack([e, We]), pos


def falsify(function, output, P, starts, lbx, ubx, unit_quaternion=True, max_iter=150):
    """Maximise ``output`` of ``function(X, P)`` with IPOPT from each start.

    X is constrained to the box [lbx, ubx] and, for the attitude checks, to
    ``|e|^2 = 1`` (first four entries).  L-BFGS Hessian (the residuals have unbounded
    second derivatives where components of e_v, Omega_e or xi vanish; IPOPT backtracks
    where a gradient is NaN, and CasADi prints a warning).  Returns a dict: starts, solved
    (IPOPT success), failed (exception or non-finite final value; counted, not hidden),
    the best value and state, and the final values of the other solves.

    Parameters
    ----------
    function : casadi.Function
        A checks Function with inputs named ``X`` and ``P``.
    output : str
        Name of the residual to maximise.
    P : array_like
        Parameter vector.
    starts : sequence of array_like
        Initial states of the IPOPT solves.
    lbx, ubx : array_like
        Lower and upper bounds of X (units of the state).
    unit_quaternion : bool
        Constrain ``|X[0:4]|^2 = 1`` (attitude checks).
    max_iter : int
        IPOPT iteration limit per start.

    Returns
    -------
    dict
        ``starts``, ``solved``, ``failed``, ``values``, ``best_value``, ``best_state``.
    """
    nx = function.size1_in(0)
    X = ca.MX.sym("X", nx)
    val = function.call({"X": X, "P": ca.DM(P)})[output]
    g = ca.sumsqr(X[0:4]) - 1.0 if unit_quaternion else ca.MX(0, 1)
    nlp = {"x": X, "f": -val, "g": g}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": max_iter, "ipopt.hessian_approximation": "limited-memory",
            "ipopt.tol": 1e-10, "ipopt.acceptable_tol": 1e-8}
    solver = ca.nlpsol("falsify", "ipopt", nlp, opts)
    check = ca.Function("chk", [X], [val])
    best_v, best_x, values, solved, failed = -np.inf, None, [], 0, 0
    for x0 in starts:
        kw = dict(x0=x0, lbx=lbx, ubx=ubx)
        if unit_quaternion:
            kw.update(lbg=0.0, ubg=0.0)
        try:
            sol = solver(**kw)
        except RuntimeError:
            failed += 1
            continue
        st = solver.stats()
        x = np.array(sol["x"]).reshape(-1)
        if unit_quaternion:
            x[:4] /= np.linalg.norm(x[:4])
        v = float(check(x))
        if not np.isfinite(v):
            failed += 1
            continue
        solved += int(st["success"])
        values.append(v)
        if v > best_v:
            best_v, best_x = v, x
    return dict(starts=len(starts), solved=solved, failed=failed, values=values, best_value=best_v, best_state=best_x)
