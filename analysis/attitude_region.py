"""What the rotors can hold: a certified region of attraction of the attitude loop (32).

Theorem 2 assumes unlimited torque.  With dV2/dt < 0 proved on the whole state space
(:func:`quadsym_analysis.attitude_interval.interval_check`), every sublevel set
{V2 <= c} with c < 4 (V2 = 4 at the unstable equilibrium e0 = -1) on which the torque that
(32) commands lies within what the rotors can produce is invariant, and every flight that
starts in it converges to e = (1, 0, 0, 0): inside it the rotors produce exactly the
commanded torque, so the loop is the one of the theorem.  The assumptions are the
theorem's and the hover's: continuous time, instantaneous rotors, Omega_d = 0 (hover), the
thrust held at m g (the position loop at rest), no disturbance.

The torque.  At hover (32) is tau = -beta_2 J sig^(r_3)(xi) + Omega x J Omega with
xi_j = b_j - a_j, b_j = sig^(1/r_2)(Omega_j), a_j = -beta_1^(1/r_2) e_j.  The rotors can
produce tau when u = M^-1 [m g, tau] (M of eq. (10), the vehicle's frame) has every
u_i = omega_i^2 in [omega_min^2, omega_max^2]: eight linear inequalities in tau.

Bounds on the set.  V1 = 2 - 2 e0 <= V2 <= c and ``|e_j| <= |e_v| <= sqrt(1 - e0^2)`` give
``|e_j| <= s(c) = sqrt(c - c^2/4)`` (1 for c >= 2) and V1 >= 2 - 2 sqrt(1 - e_j^2); each
axis's W_j of (39) is <= c - V1.  W is homogeneous of degree 2 in (a, b):
W(a, b) = a^2 w1(b/a) = b^2 w2(a/b) with w1(x) = W(1, x), w2(y) = W(y, 1), both decreasing on
[-1, 1], tabulated from arb's closed forms (:func:`quadsym_analysis.attitude_interval.
kernel_arb`), so W on a box of (a, b) is enclosed by its corners.  A grid of boxes covering
a in [0, A] and b in [-B, B] (W(a, b) = W(-a, -b)) keeps every box that may meet the set;
their extents bound ``|xi_j| <= X(c)`` and ``|Omega_j| <= Omega(c)``, hence every torque the set can
command lies in the box ``|tau_j| <= beta_2 sum_k |J_jk| X^(r_3) + |Omega x J Omega|_j`` (interval
arithmetic over ``|Omega_k| <= Omega(c)``).  :func:`certified_level` bisects the largest c whose box
passes the rotor inequalities (in floating point with a relative margin of 1e-9).

For a pilot.  A box "attitude error up to A (rotation angle), body rates up to w on each
axis" lies in {V2 <= c} when 2 - 2 cos(A/2) + 3 max W <= c, the max over ``|a_j| <=
beta_1^(1/r_2) sin(A/2)``, ``|b_j| <= w^(1/r_2)`` at the corners; :func:`boundary` gives the
largest w for each A.
"""
import numpy as np

from .attitude_interval import _bounds, cached_tables, kernel_arb, table_brackets
from .interval import Iv
from quadsym.validation import ParameterError

#: Largest level considered: V2 = 4 at the unstable equilibrium e0 = -1.
LEVEL_MAX = 4.0
#: Cells of the grid over (a, b) of one axis.
GRID = (96, 384)
#: Bisection steps on the level c.
LEVEL_STEPS = 30
#: Relative margin of the floating-point rotor inequalities.
ROTOR_MARGIN = 1e-9


def _check(name, value, ok, rule):
    """ValueError naming the argument, its value and the rule unless ``ok(value)``."""
    try:
        good = bool(ok(value))
    except (TypeError, ValueError):
        good = False
    if not good:
        raise ParameterError(f"{name} = {value!r} must be {rule}")


def _check_r(r):
    _check("r", r, lambda v: -0.5 < float(v) < 0.0, "in (-1/2, 0): the finite-time exponents of Theorem 2")


def w_arb(a, b, r):
    """``W(a, b) = r_2 int_a^b sig^(2-r_2)(u - a) |u|^(r_2-1) du`` (>= 0, even) as an arb ball.

    Parameters
    ----------
    a, b : float
        a = sig^(1/r_2)(f*_j), b = sig^(1/r_2)(Omega_e,j) (dimensionless).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0).

    Returns
    -------
    flint.arb
        A ball containing W(a, b), the j-th integral of (39) in these variables.
    """
    a, b = float(a), float(b)
    return kernel_arb(a, b, r, "W") if b >= a else kernel_arb(-a, -b, r, "W")


def w_tables(r, bits=12):
    """Tables (nodes, w1_lo, w1_hi, w2_lo, w2_hi) of w1(x) = W(1, x) and w2(y) = W(y, 1).

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0).
    bits : int
        2^bits + 1 nodes on [-1, 1].

    Returns
    -------
    tuple of numpy.ndarray
        Kept in the build cache (:func:`quadsym_analysis.attitude_interval.cached_tables`).
    """
    _check_r(r)
    _check("bits", bits, lambda v: 6 <= int(v) <= 18 and int(v) == v, "an integer in 6..18")
    return cached_tables("w", r, bits, lambda x: _bounds(w_arb(1.0, x, r)),
                         lambda y: _bounds(w_arb(y, 1.0, r)))


def w_point(a, b, tables):
    """Bounds (lo, hi) of W(a, b) at float points (arrays, broadcast together).

    Parameters
    ----------
    a, b : array_like
        Points (dimensionless).
    tables : tuple of numpy.ndarray
        :func:`w_tables`.

    Returns
    -------
    tuple of numpy.ndarray
        (lo, hi) with lo <= W(a, b) <= hi.
    """
    x, t1l, t1h, t2l, t2h = tables
    lo, hi = np.zeros(np.broadcast(a, b).shape), np.zeros(np.broadcast(a, b).shape)
    for use, den, k_lo, k_hi, first in table_brackets(a, b, x):
        tl, th = (t1l, t1h) if first else (t2l, t2h)
        v = Iv(den).sqr() * Iv(tl[k_hi], th[k_lo])              # w1, w2 decreasing: ends swap
        lo, hi = np.where(use, v.lo, lo), np.where(use, v.hi, hi)
    return np.maximum(lo, 0.0), hi


def w_box(a_lo, a_hi, b_lo, b_hi, tables):
    """Enclosure (lo, hi) of W over boxes [a_lo, a_hi] x [b_lo, b_hi] (arrays).

    W grows with ``|b - a|`` at fixed a and falls as a moves towards b at fixed b, so its sup is
    at a corner and its inf is 0 on boxes that meet the diagonal b = a, else at the corner
    nearest to it.

    Parameters
    ----------
    a_lo, a_hi : array_like
        Range of a on each box (dimensionless).
    b_lo, b_hi : array_like
        Range of b on each box (dimensionless).
    tables : tuple of numpy.ndarray
        :func:`w_tables`.

    Returns
    -------
    tuple of numpy.ndarray
        (lo, hi) with lo <= W <= hi on each box.
    """
    corners = [w_point(a, b, tables)[1] for a in (a_lo, a_hi) for b in (b_lo, b_hi)]
    hi = np.max(corners, axis=0)
    above, below = b_lo > a_hi, b_hi < a_lo
    lo = np.where(above, w_point(a_hi, b_lo, tables)[0], 0.0)
    lo = np.where(below, w_point(a_lo, b_hi, tables)[0], lo)
    return lo, hi


def _up_pow(x, k):
    """x^k (x >= 0) rounded up, with the widening of every power (:meth:`Iv.abs_pow`)."""
    return Iv(x).abs_pow(k).hi


def unit_bounds(beta_1, r, tables, grid=GRID):
    """Upper bounds (X1, B1) of ``|b - a|`` and ``|b|`` on the set {(a/beta_1^(1/r_2))^2 + W(a, b) <= 1}.

    Axis j's share of V2 is at least phi_j = e_j^2 + W_j (``V1 = 2 - 2 e0 >= 1 - e0^2 = |e_v|^2``),
    and phi_j is homogeneous of degree 2 in (a_j, b_j), so {phi_j <= c_j} is sqrt(c_j) times
    this set.  A grid of boxes over a in [0, beta_1^(1/r_2)], b in [-B, B] (B doubled until the
    outer boxes leave the set; W(a, b) = W(-a, -b)) keeps every box that may meet it.

    Parameters
    ----------
    beta_1 : float
        Gain beta_1 of (32), > 0.
    r : float
        Exponent r, in (-1/2, 0).
    tables : tuple of numpy.ndarray
        :func:`w_tables`.
    grid : tuple of int
        Cells (in a, in b).

    Returns
    -------
    tuple of float
        (X1, B1), dimensionless ((rad/s)^(1/r_2)).
    """
    _check_r(r)
    _check("beta_1", beta_1, lambda v: np.isfinite(v) and v > 0, "a finite number > 0")
    r2 = 1.0 + float(r)
    cb = Iv(float(beta_1)).abs_pow(1.0 / r2)                  # beta_1^(1/r_2)
    c_lo, A = float(cb.lo), float(cb.hi)
    B = max(A, 1.0)
    na, nb = grid
    for _ in range(60):
        ae, be = np.linspace(0.0, A, na + 1), np.linspace(-B, B, nb + 1)
        AL, BL = np.meshgrid(ae[:-1], be[:-1], indexing="ij")
        AH, BH = np.meshgrid(ae[1:], be[1:], indexing="ij")
        wlo, _ = w_box(AL, AH, BL, BH, tables)
        e2 = (AL / c_lo) ** 2 * (1 - 1e-14)                    # e_j^2 >= (a_lo / beta_1^(1/r_2))^2
        keep = ~(e2 + wlo > 1.0 + 1e-14)
        if not keep[:, [0, -1]].any():
            break
        B *= 2
    else:
        raise ArithmeticError("no finite bound on b: the grid never closed")
    X = float(np.max(np.where(keep, np.maximum(BH - AL, AH - BL), 0.0)))
    Bm = float(np.max(np.where(keep, np.maximum(np.abs(BL), np.abs(BH)), 0.0)))
    return X * (1 + 1e-15), Bm * (1 + 1e-15)


def torque_bounds(levels, gains, J, unit):
    """Upper bounds t_i (N m) of ``|tau_i|`` of (32) at hover when axis k's share phi_k <= levels[k].

    Parameters
    ----------
    levels : array_like
        (3, N) shares c_k (>= 0) of N allocations.
    gains : quadsym.Gains
        beta_2 and r of (32).
    J : array_like
        (3, 3) inertia, kg m^2.
    unit : tuple of float
        :func:`unit_bounds`.

    Returns
    -------
    numpy.ndarray
        (3, N) bounds, N m.
    """
    r = float(gains.r)
    r2, r3 = 1.0 + r, 1.0 + 2.0 * r
    X1, B1 = unit
    root = np.sqrt(np.maximum(np.asarray(levels, float), 0.0)) * (1 + 1e-15)
    xr = _up_pow(X1 * root, r3) * (1 + 1e-15)                       # |sig^(r_3)(xi_k)|
    om = _up_pow(B1 * root, r2) * (1 + 1e-15)                       # |Omega_k|
    J = np.asarray(J, float)
    fb = float(gains.beta_2) * (np.abs(J) @ xr) * (1 + 1e-14)
    gyro = gyro_bound(J, om)
    return (fb + gyro) * (1 + 1e-14)


def gyro_bound(J, omega):
    """Upper bounds of ``|(Omega x J Omega)_i|`` (N m) over ``|Omega_k| <= omega[k]`` (rad/s).

    (Omega x J Omega)_i = sum_{j,l} C_i[j, l] Omega_j Omega_l with C_i[j, l] =
    sum_k eps_ijk J_kl; the symmetric coefficient C_i[j, l] + C_i[l, j] of each product is
    summed first, so the terms of a diagonal J that cancel exactly ((J_y - J_x) Omega_x Omega_y
    about z) do cancel.  Sums of non-negative products, widened by 1e-13 relative.

    Parameters
    ----------
    J : array_like
        (3, 3) inertia, kg m^2.
    omega : array_like
        Bounds of ``|Omega_k|``, rad/s: (3,) or (3, N).

    Returns
    -------
    numpy.ndarray
        (3,) or (3, N) bounds, N m.
    """
    J = np.asarray(J, float)
    om = np.asarray(omega, float)
    eps = np.zeros((3, 3, 3))
    for i, j, k in ((0, 1, 2), (1, 2, 0), (2, 0, 1)):
        eps[i, j, k], eps[i, k, j] = 1.0, -1.0
    out = []
    for i in range(3):
        C = eps[i] @ J                                   # C[j, l] = sum_k eps_ijk J_kl
        total = np.zeros(om.shape[1:])
        for j in range(3):
            for l in range(j, 3):
                coef = abs(C[j, l] + (C[l, j] if l != j else 0.0))
                total = total + coef * om[j] * om[l]
        out.append(total * (1 + 1e-13))
    return np.array(out)


def rotors_hold(t, vehicle):
    """Whether every torque with ``|tau_j| <= t_j`` is produced at thrust m g within the rotor limits.

    Parameters
    ----------
    t : array_like
        (3,) or (3, N) torque bounds, N m.
    vehicle : quadsym.Vehicle
        Mixer of (10) (frame), mass, rotor speed limits.

    Returns
    -------
    bool or numpy.ndarray
        True where u = M^-1 [m g, tau] lies in [omega_min^2, omega_max^2] for every such tau
        (in floating point with the relative margin :data:`ROTOR_MARGIN`).
    """
    from quadsym.model import mixer_matrix
    v = vehicle
    M = np.array(mixer_matrix(v.b, v.kappa, v.d, v.arm), dtype=float)
    Minv = np.linalg.inv(M)
    t = np.asarray(t, float)
    mid = (Minv[:, 0] * v.m * v.g).reshape(4, *([1] * (t.ndim - 1)))
    rad = np.abs(Minv[:, 1:]) @ t
    slack = ROTOR_MARGIN * (np.abs(mid) + rad)
    ok = np.all((mid - rad - slack >= v.omega_min ** 2) & (mid + rad + slack <= v.omega_max ** 2), axis=0)
    return bool(ok) if t.ndim == 1 else ok


#: Cells per side of the grid over the split (c_1, c_2, c_3) of a level among the axes.
SPLIT_GRID = 32


def _simplex_cells(g=SPLIT_GRID):
    """Upper corners (3, N) of cells covering {f_1 + f_2 + f_3 = 1, f >= 0} (fractions)."""
    edges = np.arange(g + 1) / g
    f1, f2 = np.meshgrid(edges[:-1], edges[:-1], indexing="ij")
    inside = (f1 + f2 <= 1.0).reshape(-1)
    f1, f2 = f1.reshape(-1)[inside], f2.reshape(-1)[inside]
    return np.stack([f1 + 1.0 / g, f2 + 1.0 / g, np.maximum(1.0 - f1 - f2, 0.0)])


def certified_level(gains, vehicle, tables=None, steps=LEVEL_STEPS, grid=GRID):
    """The largest level c < 4 (to ``steps`` bisections) at which the rotors hold every torque.

    On {V2 <= c}, sum_k phi_k <= c; the torque bounds grow with each share, so the cells of
    the split c_k = c f_k (:func:`_simplex_cells`, upper corners) cover every state.

    Parameters
    ----------
    gains : quadsym.Gains
        Gains of (32), r in (-1/2, 0).
    vehicle : quadsym.Vehicle
        The vehicle.
    tables : tuple of numpy.ndarray, optional
        :func:`w_tables` (default: built for ``gains.r``).
    steps : int
        Bisection steps.
    grid : tuple of int
        Cells of :func:`unit_bounds`.

    Returns
    -------
    dict
        ``level`` (0.0 if none), ``torque_bound`` (N m per axis at the level, each axis's
        worst split), ``hover_authority`` (N m per axis, the others 0), ``unit_bounds``.
    """
    from quadsym.authority import torque_authority
    _check_r(gains.r)
    _check("steps", steps, lambda v: int(v) >= 1, "an integer >= 1")
    tables = w_tables(float(gains.r)) if tables is None else tables
    unit = unit_bounds(gains.beta_1, gains.r, tables, grid)
    cells = _simplex_cells()
    J = np.asarray(vehicle.J, float)
    lo, hi = 0.0, LEVEL_MAX
    for _ in range(int(steps)):
        mid = 0.5 * (lo + hi)
        if np.all(rotors_hold(torque_bounds(mid * cells * (1 + 1e-15), gains, J, unit), vehicle)):
            lo = mid
        else:
            hi = mid
    out = dict(level=lo, hover_authority=torque_authority(vehicle).tolist(),
               unit_bounds=dict(xi=unit[0], b=unit[1]))
    out["torque_bound"] = torque_bounds(lo * cells, gains, J, unit).max(axis=1).tolist()
    return out


def box_level(angle_deg, rate, beta_1, r, tables, split_grid=SPLIT_GRID):
    """Upper bounds of V2 on the boxes (rotation angle <= angle_deg, ``|Omega_j| <= rate`` rad/s).

    V1 <= 2 - 2 cos(A/2); the error's vector part is sin(A/2) n with ``|n| = 1``, so
    a_j = -beta_1^(1/r_2) e_j has sum a_j^2 = T = beta_1^(2/r_2) sin^2(A/2).  Each axis adds
    at most ``h(|a_j|) = W(-|a_j|, w^(1/r_2))`` (increasing in ``|a_j|``), and the sup of
    h(sqrt t_1) + h(sqrt t_2) + h(sqrt t_3) over t_1 + t_2 + t_3 = T is bounded on a grid of
    (t_1, t_2) cells by the cells' upper corners.

    Parameters
    ----------
    angle_deg : array_like
        Largest attitude error, the rotation angle, degrees in [0, 180].
    rate : array_like
        Largest body rate about each axis, rad/s (>= 0); broadcast with ``angle_deg``.
    beta_1, r : float
        Gains of (32).
    tables : tuple of numpy.ndarray
        :func:`w_tables`.
    split_grid : int
        Cells per side of the (t_1, t_2) grid.

    Returns
    -------
    numpy.ndarray
        Upper bounds of V2, one per box.
    """
    _check_r(r)
    _check("angle_deg", angle_deg, lambda v: np.all((np.asarray(v, float) >= 0) & (np.asarray(v, float) <= 180)),
           "in [0, 180] degrees")
    _check("rate", rate, lambda v: np.all(np.isfinite(np.asarray(v, float)) & (np.asarray(v, float) >= 0)),
           "a finite rate >= 0 (rad/s)")
    r2 = 1.0 + float(r)
    ang, rate = np.broadcast_arrays(np.asarray(angle_deg, float), np.asarray(rate, float))
    ang, rate = ang.reshape(-1), rate.reshape(-1)
    half = np.radians(ang) / 2
    s = np.minimum(np.sin(half) * (1 + 1e-15) + 1e-300, 1.0)
    v1 = (2 - 2 * np.cos(half) * (1 - 1e-15)) * (1 + 1e-15)
    c = float(Iv(float(beta_1)).abs_pow(1.0 / r2).hi)
    T = (c * s) ** 2 * (1 + 1e-14)
    B = np.where(rate > 0, _up_pow(rate, 1.0 / r2), 0.0)
    g = int(split_grid)
    edges = np.arange(g + 1) / g
    t1l, t2l = np.meshgrid(edges[:-1], edges[:-1], indexing="ij")
    inside = (t1l + t2l <= 1.0).reshape(-1)
    t1l, t2l = t1l.reshape(-1)[inside], t2l.reshape(-1)[inside]
    t1h, t2h = t1l + 1.0 / g, t2l + 1.0 / g
    t3h = np.maximum(1.0 - t1l - t2l, 0.0)

    def h(frac):                                 # frac (cells,) of T, per box: (boxes, cells)
        a = np.sqrt(np.minimum(frac, 1.0)[None, :] * T[:, None]) * (1 + 1e-15)
        return w_point(-a, B[:, None], tables)[1]
    total = h(t1h) + h(t2h) + h(t3h)
    w = total.max(axis=1) * (1 + 1e-14)
    return (v1 + w) * (1 + 1e-15)


def boundary(level, beta_1, r, tables, angles_deg=None, steps=40):
    """The largest rate w(A) (rad/s) with box_level(A, w) <= level, for each angle A.

    Parameters
    ----------
    level : float
        The certified level c.
    beta_1, r : float
        Gains of (32).
    tables : tuple of numpy.ndarray
        :func:`w_tables`.
    angles_deg : array_like, optional
        Angles (default: 41 from 0 to the largest angle at rest, found by bisection).
    steps : int
        Bisection steps per angle.

    Returns
    -------
    tuple of numpy.ndarray
        (angles_deg, rates): every box (error <= A, rates <= w(A)) lies in {V2 <= level};
        the rate is -1 where even the state at rest with error A may be outside.
    """
    _check("level", level, lambda v: np.isfinite(v) and 0 < v <= LEVEL_MAX, f"in (0, {LEVEL_MAX:g}]")
    if angles_deg is None:                      # 0 .. the largest angle at rest, 41 points
        lo, hi = 0.0, 180.0
        if box_level(hi, 0.0, beta_1, r, tables)[0] <= level:
            lo = hi
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if box_level(mid, 0.0, beta_1, r, tables)[0] <= level else (lo, mid)
        angles = np.linspace(0.0, lo, 41)
    else:
        angles = np.asarray(angles_deg, float)
    ok0 = box_level(angles, 0.0, beta_1, r, tables) <= level
    lo, hi = np.zeros(angles.size), np.ones(angles.size)
    for _ in range(40):                          # an upper end outside the set
        grow = ok0 & (box_level(angles, hi, beta_1, r, tables) <= level) & (hi < 1e6)
        if not grow.any():
            break
        lo, hi = np.where(grow, hi, lo), np.where(grow, 2 * hi, hi)
    for _ in range(int(steps)):
        mid = 0.5 * (lo + hi)
        inside = box_level(angles, mid, beta_1, r, tables) <= level
        lo, hi = np.where(inside, mid, lo), np.where(inside, hi, mid)
    return angles, np.where(ok0, lo, -1.0)


#: What the certificate assumes (reported with it).
ASSUMPTIONS = ("continuous time (the sampled loop is not covered)", "instantaneous rotors (motor_tau = 0)",
               "hover: Omega_d = 0, thrust held at m g", "no disturbance",
               "dV2/dt < 0 proved on the whole state space for these gains")


def region_of_attraction(gains, vehicle, angles_deg=None):
    """The certified level, its torque bounds and the pilot's boundary for ``gains`` and ``vehicle``.

    Only meaningful where dV2/dt < 0 is proved for ``gains`` (the caller says whether it is).

    Parameters
    ----------
    gains : quadsym.Gains
        Gains of (32), r in (-1/2, 0).
    vehicle : quadsym.Vehicle
        The vehicle (inertia, mixer, rotor limits).
    angles_deg : array_like, optional
        Angles of the boundary (default: :func:`boundary`'s).

    Returns
    -------
    dict
        ``level``, ``limited_by``, ``torque_bound`` and ``hover_authority`` (N m), ``boundary`` (angles_deg,
        rates_rad_s), ``boxes`` (the largest angle at rest, the largest rate at zero
        error, the largest box in normalised terms), ``statement``, ``assumptions``.
    """
    tables = w_tables(float(gains.r))
    out = certified_level(gains, vehicle, tables)
    out.update(beta_1=float(gains.beta_1), beta_2=float(gains.beta_2), r=float(gains.r),
               assumptions=list(ASSUMPTIONS))
    capped = out["level"] >= LEVEL_MAX * (1 - 1e-6)
    out["limited_by"] = ("V2 < 4, the unstable equilibrium e0 = -1 (the rotors hold every torque below it)"
                         if capped else "the rotors (a larger level commands a torque they cannot make)")
    if out["level"] <= 0:
        out.update(boundary=None, boxes=None, statement="no sublevel set of V2 keeps the commanded "
                   "torque within the rotors' limits")
        return out
    ang, rate = boundary(out["level"], gains.beta_1, gains.r, tables, angles_deg)
    out["boundary"] = dict(angles_deg=ang.tolist(), rates_rad_s=rate.tolist())
    ok = rate >= 0
    a_max = float(ang[ok].max()) if ok.any() else 0.0
    w_max = float(rate[ok].max()) if ok.any() else 0.0
    score = np.where(ok, (ang / max(a_max, 1e-300)) * (rate / max(w_max, 1e-300)), -1.0)
    k = int(np.argmax(score))
    out["boxes"] = dict(at_rest=dict(angle_deg=a_max, rate_rad_s=0.0),
                        level_attitude=dict(angle_deg=0.0, rate_rad_s=w_max),
                        balanced=dict(angle_deg=float(ang[k]), rate_rad_s=float(rate[k])))
    b = out["boxes"]["balanced"]
    out["statement"] = (f"every initial attitude error up to {_down(b['angle_deg'])} deg with body rates up "
                        f"to {_down(b['rate_rad_s'])} rad/s about each axis is proved to converge with "
                        f"these rotors (and up to {_down(a_max)} deg at rest, up to {_down(w_max)} rad/s "
                        f"at zero error); limited by {out['limited_by'].split(' (')[0]}")
    return out


def _down(x, sig=3):
    """``x`` >= 0 printed to ``sig`` significant figures, rounded down (a certified bound
    must not be overstated by its rounding)."""
    import math
    if not x > 0:
        return "0"
    m = 10.0 ** (math.floor(math.log10(x)) - (sig - 1))
    v = math.floor(x / m) * m
    return f"{v:.{max(0, -int(math.floor(math.log10(m))))}f}"


def prove_eq51_hemisphere(r, tables=None, cells=1536):
    """Prove (51) on e0 >= 0: V2 <= rho (sum e_j^2 + sum xi_j^2) with rho = 2, for every beta_1.

    On e0 >= 0, ``V1 = (1 - e0)^2 + |e_v|^2 <= 2 |e_v|^2`` ((49)), so (51) follows from
    W(a, b) <= 2 (b - a)^2 on each axis (a, b as in the module docstring; beta_1 drops out).
    W and (b - a)^2 are homogeneous of degree 2 and W is even, so it suffices on the faces
    b = 1, a in [-1, 1] and a = 1, b in [-1, 1].  Near the diagonal (``|xi| = |b - a| <= 1/2``)
    ``W(a, a + xi) <= r_2 m^(r_2-1) |xi|^(3-r_2) / (3 - r_2)``, ``m = min |u|`` on ``[a, b] >= 1 - |xi|``,
    so ``W / xi^2 <= (r_2 / (3 - r_2)) (|xi| / (1 - |xi|))^(1-r_2) <= r_2 / (3 - r_2) < 2``; on
    the rest, ``cells`` cells per face, each with W's corner bound against 2 min xi^2.

    Parameters
    ----------
    r : float
        Exponent r, in (-1/2, 0).
    tables : tuple of numpy.ndarray, optional
        :func:`w_tables`.
    cells : int
        Cells per face.

    Returns
    -------
    dict
        ``proved`` (bool), ``max_ratio`` (upper bound of W / (2 xi^2) on the cells, < 1 when
        proved), ``near_diagonal_bound`` (the bound of W / xi^2 there), ``method``.
    """
    _check_r(r)
    _check("cells", cells, lambda v: int(v) >= 1 and int(v) == v, "an integer >= 1")
    r2 = 1.0 + float(r)
    tables = w_tables(float(r)) if tables is None else tables
    near = r2 / (3.0 - r2) * (1 + 1e-12)                 # times (|xi|/(1-|xi|))^(1-r_2) <= 1
    worst = 0.0
    for face in ("b=1", "a=1"):
        # the part of the face with |xi| >= 1/2: a in [-1, 1/2] (b = 1), b in [-1, 1/2] (a = 1)
        edges = np.linspace(-1.0, 0.5, int(cells) + 1)
        lo, hi = edges[:-1], edges[1:]
        one = np.ones_like(lo)
        _, w_hi = w_box(lo, hi, one, one, tables) if face == "b=1" else w_box(one, one, lo, hi, tables)
        xi_min = 1.0 - hi                                # |xi| = 1 - (the free coordinate)
        ratio = w_hi / (2.0 * xi_min ** 2 * (1 - 1e-15)) * (1 + 1e-15)
        worst = max(worst, float(ratio.max()))
    proved = worst < 1.0 and near < 2.0
    return dict(proved=bool(proved), max_ratio=worst, near_diagonal_bound=near,
                method="W(a, b) <= 2 (b - a)^2 per axis (V1 <= 2|e_v|^2 on e0 >= 0): a closed-form "
                       "bound near the diagonal, W's monotone corner bounds (arb tables) elsewhere",
                domain="every state with e0 >= 0, any beta_1 (the inequality does not involve beta_2)")
