"""Test inputs for the C export, and fixed input/output vectors for the C test program.

:func:`random_inputs` draws controller inputs that exercise every regime the
comparison must cover: position and velocity errors inside and outside the saturation
of sat_a (``|e| < 1``, ``|e| > 1``), errors near zero where sig^a is steep (``|e|`` down to
1e-12, and exactly 0), a near-hover regime where the attitude error and Omega_e are
tiny (sig^(r_3) steep), yaw near Assumption 1's limit ``|psi| -> pi/2``, antipodal
quaternions (a sample repeated with -q), and slightly non-unit quaternions (which the
step normalises).

:func:`write_vectors` runs the Python reference (:class:`quadsym.Controller`) on a
fixed script of such inputs, bad inputs (NaN, +-Inf, ``|q|`` far from 1, a NaN parameter,
parameters out of range, a finite state whose result overflows), a reset and run-time parameter changes,
the safe output after corrupted parameters (the last accepted omega_min: before and after
an accepted step, after reset and init),
and writes the expected return codes and rotor speeds as C99 hex floats (``%a``, exact)
for ``codegen/ctest/ctrl_test.c``.  File format, one record per line::

    precision double|float
    tolerance TOL                |w^2 - w_expected^2| <= TOL omega_max^2
    init | reset
    param NAME VALUE             sets ctrl.params.NAME
    step RC x*13 ref*3 w*4       expected return code and rotor speeds
"""
import math

import numpy as np

from quadsym import layout
from quadsym.defaults import SEED
from quadsym.controller import Controller
from quadsym.params import Params
from quadsym.theta import CONTROLLER_THETA_NAMES

#: Stated tolerances of the C export against the Python reference, on rotor speeds:
#: ``|w_C^2 - w_py^2| <= TOL omega_max^2`` (the error in each rotor's thrust as a fraction of
#: its full thrust; w^2 rather than w because w = sqrt(w^2) amplifies any error near
#: w = 0).  Double: 1e-12 (measured: 0, the generated C performs the same operations as
#: CasADi's virtual machine).  Float: 1e-5 (measured max 1.0e-6 over 100,000 random
#: inputs with memory carried), against the reference evaluated on the float-rounded
#: inputs and parameters the float controller actually receives.
TOLERANCES = {"double": 1e-12, "float": 1e-5}


def representable(a, precision):
    """``a`` rounded to what a ``precision`` controller receives (float32 for float).

    Parameters
    ----------
    a : array_like
        Values of any shape (in their own units; rounding keeps the unit).
    precision : "double" or "float"
        The controller's arithmetic type.

    Returns
    -------
    numpy.ndarray of float64
        ``a`` unchanged for double, rounded to the nearest float32 for float.
    """
    a = np.asarray(a, dtype=float)
    return a.astype(np.float32).astype(float) if precision == "float" else a


def _signed(rng, mag):
    return np.where(rng.random(mag.shape) < 0.5, -mag, mag)


def _errors(rng, n, outside):
    """Errors: 0 inside (-1, 1); 1 outside (``1 < |e| < outside``); 2 near 0; 3 exactly 0."""
    kind = rng.choice(4, size=(n, 3), p=[0.45, 0.25, 0.25, 0.05])
    inside = rng.uniform(-1, 1, (n, 3))
    out = _signed(rng, rng.uniform(1, outside, (n, 3)))
    tiny = _signed(rng, 10.0 ** rng.uniform(-12, -2, (n, 3)))
    return np.select([kind == 0, kind == 1, kind == 2], [inside, out, tiny], 0.0)


def euler_to_quaternion(phi, theta, psi):
    """Z-Y-X Euler angles (arrays (n,), rad) -> (n, 4) quaternions, by quadsym's own builder
    (:func:`quadsym.quaternion.euler_to_quaternion`, the exact inverse of eq. (6)).

    Parameters
    ----------
    phi, theta, psi : array_like, shape (n,)
        Roll, pitch and yaw angles (rad).

    Returns
    -------
    numpy.ndarray, shape (n, 4)
        Unit quaternions, scalar first, body -> inertial.
    """
    import casadi as ca
    from quadsym import quaternion as quat
    e = ca.SX.sym("e", 3)
    f = ca.Function("e2q", [e], [quat.euler_to_quaternion(e[0], e[1], e[2])])
    phi, theta, psi = (np.atleast_1d(np.asarray(a, float)) for a in (phi, theta, psi))
    return np.array(f.map(phi.size)(np.vstack([phi, theta, psi]))).T


def random_inputs(n, seed=SEED, antipodal_fraction=0.1, hover_fraction=0.15):
    """``(states (n, 13), refs (n, 3))`` covering the regimes listed in the module doc.

    Parameters
    ----------
    n : int
        Number of samples.
    seed : int
        Seed of :func:`numpy.random.default_rng`.
    antipodal_fraction : float
        Probability (0 to 1) that a sample is the previous one with -q.
    hover_fraction : float
        Probability (0 to 1) that a sample is in the near-hover regime.

    Returns
    -------
    states : numpy.ndarray, shape (n, 13)
        Position (m), velocity (m/s), slightly non-unit quaternion, body rate (rad/s).
    refs : numpy.ndarray, shape (n, 3)
        Position set-points (m).
    """
    rng = np.random.default_rng(seed)
    ref = rng.uniform(-5, 5, (n, 3))
    p = ref - _errors(rng, n, 20.0)
    v = -_errors(rng, n, 10.0)
    phi = rng.uniform(-1.2, 1.2, n)
    theta = rng.uniform(-1.2, 1.2, n)
    psi = rng.uniform(-math.pi, math.pi, n)
    near_limit = rng.random(n) < 0.2
    psi[near_limit] = _signed(rng, math.pi / 2 - 10.0 ** rng.uniform(-8, -1, near_limit.sum()))
    om = np.select([rng.random((n, 3)) < 0.5, rng.random((n, 3)) < 0.5],
                   [rng.uniform(-1, 1, (n, 3)), _signed(rng, 10.0 ** rng.uniform(-12, -3, (n, 3)))],
                   rng.uniform(-10, 10, (n, 3)))
    hover = rng.random(n) < hover_fraction
    k = hover.sum()
    p[hover] = ref[hover] + _signed(rng, 10.0 ** rng.uniform(-10, -3, (k, 3)))
    v[hover] = _signed(rng, 10.0 ** rng.uniform(-10, -3, (k, 3)))
    phi[hover], theta[hover], psi[hover] = (_signed(rng, 10.0 ** rng.uniform(-10, -3, k))
                                            for _ in range(3))
    om[hover] = _signed(rng, 10.0 ** rng.uniform(-10, -3, (k, 3)))
    q = euler_to_quaternion(phi, theta, psi)
    q *= np.where(rng.random(n) < 0.5, 1.0, -1.0)[:, None]          # q and -q are the same attitude
    q *= (1.0 + rng.uniform(-0.05, 0.05, n))[:, None]               # slightly non-unit: normalised
    x = np.column_stack([p, v, q, om])
    anti = np.flatnonzero(rng.random(n - 1) < antipodal_fraction)    # sample k+1 = sample k with -q
    x[anti + 1] = x[anti]
    x[anti + 1, layout.Q] *= -1.0
    ref[anti + 1] = ref[anti]
    return x, ref


#: Samples per CasADi mapaccum of :func:`reference_run` (building one mapaccum over 10^5
#: samples takes ~8 s, evaluating it 0.5 s; chunks of this size cost a few ms to build).
REFERENCE_CHUNK = 2000


def reference_run(function, X, R, theta):
    """The reference ``function`` (x, ref, mem, theta) over (n, 13) / (n, 3) inputs with
    the memory carried from zero, evaluated by CasADi's virtual machine as mapaccums of
    :data:`REFERENCE_CHUNK` samples (the memory carried from one to the next, so the same
    operations as one mapaccum over all n): (w, mem, aux) as (n, .) arrays.

    Parameters
    ----------
    function : casadi.Function
        The controller step ``(x, ref, mem, theta) -> (w, mem_next, aux)``
        (:func:`quadsym.controller.controller_function`).
    X : numpy.ndarray, shape (n, 13)
        States: position (m), velocity (m/s), quaternion, body rate (rad/s).
    R : numpy.ndarray, shape (n, 3)
        Position set-points (m).
    theta : array_like, shape (25,)
        Controller parameters in CONTROLLER_THETA_NAMES order (SI units).

    Returns
    -------
    w : numpy.ndarray, shape (n, 4)
        Rotor speeds (rad/s).
    mem : numpy.ndarray, shape (n, 12)
        Controller memory after each step.
    aux : numpy.ndarray, shape (n, NAUX)
        Diagnostics of each step (:data:`quadsym.layout.AUX_NAMES`, SI units).
    """
    n = X.shape[0]
    mem = np.zeros(layout.NMEM)
    outs, maps = ([], [], []), {}
    for k in range(0, n, REFERENCE_CHUNK):
        m = min(REFERENCE_CHUNK, n - k)
        if m not in maps:
            maps[m] = function.mapaccum("reference_run", m, [2], [1], {})
        W, M, A = maps[m](X[k:k + m].T, R[k:k + m].T, mem, theta)
        for acc, val in zip(outs, (W, M, A)):
            acc.append(np.array(val).T)
        mem = outs[1][-1][-1]
    return tuple(np.concatenate(acc) for acc in outs)


def _hex(v):
    return float(v).hex()


def vector_script(export, params=None, n_random=120, seed=7):
    """The fixed script: list of records, expected values from the Python reference.

    Parameters
    ----------
    export : quadsym_codegen.export.Export
        The export the script tests (its controller, Omega_d mode, precision, theta).
    params : quadsym.Params, optional
        The parameters the export was made with (the paper's section 4 if omitted);
        their theta must equal ``export.theta``.
    n_random : int
        Number of random input samples (:func:`random_inputs`), half before and half
        after the bad-input and parameter records.
    seed : int
        Seed of those inputs.

    Returns
    -------
    list of tuple
        ``("init",)``, ``("reset",)``, ``("param", name, value)`` and
        ``("step", rc, x (13,), ref (3,), w (4,))`` records (x in m, m/s, quaternion,
        rad/s; ref in m; expected rotor speeds w in rad/s).

    Raises
    ------
    ValueError
        ``export.theta`` differs from the Python reference's theta.
    """
    opts = export.options
    params = Params() if params is None else params
    py = Controller(opts.controller, omega_d=opts.omega_d, params=params)
    if not np.array_equal(py.theta, export.theta):
        raise ValueError("export.theta differs from the Python reference's theta")
    prec = opts.precision
    py.theta = representable(py.theta, prec)
    theta0 = py.theta.copy()
    X, R = random_inputs(n_random, seed=seed)
    with np.errstate(over="ignore"):
        X, R = representable(X, prec), representable(R, prec)
    good_x, good_r = X[0].copy(), R[0].copy()
    recs = [("init",)]
    # the safe output of a rejected step: omega_min of the last parameters a step
    # accepted (rc 0 or 6: valid parameters), 0 before any (the header's policy)
    i_omega_min = CONTROLLER_THETA_NAMES.index("omega_min")
    accepted = {"omega_min": 0.0}

    def step(x, r, expect_rc=0):
        x, r = representable(x, prec), representable(r, prec)
        if expect_rc in (0, 6):
            accepted["omega_min"] = float(py.theta[i_omega_min])
        if expect_rc == 0:
            w = py.step(x, r)[list(export.motor_map)]    # in the export's motor order
        else:
            w = np.full(layout.NU, accepted["omega_min"])
        if expect_rc == 6:
            py.reset()            # the header's recovery: rc 6 re-initialises the memory
        recs.append(("step", expect_rc, np.asarray(x, float), np.asarray(r, float), w))

    def bad_state(x, r, rc):
        x, r = representable(x, prec), representable(r, prec)
        try:
            py.step(x, r)
        except ValueError:
            pass
        else:
            raise AssertionError(f"Python reference accepted a bad input (expected C code {rc})")
        step(x, r, rc)

    def param(name, value):
        value = float(representable(value, prec))
        py.theta[CONTROLLER_THETA_NAMES.index(name)] = value
        recs.append(("param", name, float(value)))

    def undo(name):
        param(name, float(theta0[CONTROLLER_THETA_NAMES.index(name)]))

    for k in range(n_random // 2):
        step(X[k], R[k])
    for idx in (0, 6, 9, 12):
        for bad in (math.nan, math.inf, -math.inf):
            x = good_x.copy()
            x[idx] = bad
            bad_state(x, good_r, 2)
    for bad in (math.nan, math.inf, -math.inf):
        r = good_r.copy()
        r[1] = bad
        bad_state(good_x, r, 3)
    for scale in (1.2, 0.85, 0.0, 1e30):
        x = good_x.copy()
        x[layout.Q] = x[layout.Q] / np.linalg.norm(x[layout.Q]) * scale
        bad_state(x, good_r, 4)
    for scale in (1.05, 0.95):                                      # accepted and normalised
        x = good_x.copy()
        x[layout.Q] = x[layout.Q] / np.linalg.norm(x[layout.Q]) * scale
        step(x, good_r)
    param("K_px", math.nan)
    step(good_x, good_r, 5)
    undo("K_px")
    param("b", 0.0)                                       # T/(4b) = Inf would be masked by the clip
    step(good_x, good_r, 5)
    undo("b")
    param("omega_min", 500.0)                             # omega_min >= omega_max
    step(good_x, good_r, 5)
    undo("omega_min")
    x = good_x.copy()
    x[layout.OMEGA] = 1e30 if opts.precision == "float" else 1e200   # finite; Omega x J Omega = Inf
    step(x, good_r, 6)
    step(good_x, good_r)
    # the safe output is the last ACCEPTED omega_min, never a rejected one (issue 9.6)
    param("omega_min", 30.0)
    step(good_x, good_r)                                              # accepted: 30
    param("b", -1.0)                                                  # b < 0 ...
    param("omega_min", 390.0)                                         # ... omega_min valid
    step(good_x, good_r, 5)
    with np.errstate(over="ignore"):
        param("omega_min", 1e300)                                     # float: +Inf
    step(good_x, good_r, 5)
    param("omega_min", math.nan)
    step(good_x, good_r, 5)
    undo("b")
    param("omega_min", 100.0)                                         # valid, not yet accepted
    x = good_x.copy()
    x[0] = math.nan
    step(x, good_r, 2)                                                # rejected first: 30
    param("omega_min", 30.0)
    step(good_x, good_r)
    recs.append(("reset",))
    py.reset()
    param("b", -1.0)
    param("omega_min", 390.0)
    step(good_x, good_r, 5)                                           # reset keeps 30
    undo("b")
    param("omega_min", 30.0)
    param("psi_d", 1.5)                                               # near Assumption 1's limit
    param("K_px", 2.0)
    param("omega_max", 300.0)
    for k in range(n_random // 2, n_random):
        step(X[k], R[k])
    recs.append(("init",))                                            # nothing accepted: 0
    py = Controller(opts.controller, omega_d=opts.omega_d, params=params)
    py.theta = theta0.copy()
    accepted["omega_min"] = 0.0
    param("b", -1.0)
    param("omega_min", 390.0)
    step(good_x, good_r, 5)
    return recs


def write_vectors(path, export, params=None, n_random=120, seed=7):
    """Write the script of :func:`vector_script` for the export's precision.

    Parameters
    ----------
    path : str or path
        The file to write (``test_vectors.txt``; the format of the module doc).
    export : quadsym_codegen.export.Export
        The export the vectors test.
    params : quadsym.Params, optional
        The parameters the export was made with (the paper's section 4 if omitted).
    n_random : int
        Number of random input samples.
    seed : int
        Seed of those inputs.

    Returns
    -------
    str
        The text written.
    """
    tol = TOLERANCES[export.options.precision]
    lines = [f"# quadsym C test vectors: controller {export.options.controller}, omega_d "
             f"{export.options.omega_d}; expected values from quadsym.Controller",
             f"precision {export.options.precision}", f"tolerance {_hex(tol)}"]
    for rec in vector_script(export, params, n_random, seed):
        if rec[0] in ("init", "reset"):
            lines.append(rec[0])
        elif rec[0] == "param":
            lines.append(f"param {rec[1]} {_hex(rec[2])}")
        else:
            _, rc, x, r, w = rec
            lines.append(" ".join(["step", str(rc)] + [_hex(a) for a in (*x, *r, *w)]))
    text = "\n".join(lines) + "\n"
    with open(path, "w") as fh:
        fh.write(text)
    return text
