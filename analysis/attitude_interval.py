"""A rigorous check that dV2/dt < 0 (V2 of (39)) along (30) under (32): interval branch and bound.

The closed loop.  Under (32) the feed-forward cancels J, Omega_d and dOmega_d/dt from (30):
de/dt = E(e) Omega_e / 2 (31), dOmega_e/dt = -beta_2 sig^(r_3)(xi), xi of (38).  Along it,
with a_j = -c e_j (c = beta_1^(1/r_2)), b_j = sig^(1/r_2)(Omega_e,j), xi = b - a, p = 2 - r_2
and the chain rule of :func:`quadsym_analysis.attitude_lyapunov.fast_check_expressions`,

    ``dV2/dt = e_v.Omega_e - beta_2 sum_j |xi_j|^(1+r_2)``
             + (p c / 2) sum_j M_j (e0 Omega_e,j + (e_v x Omega_e)_j),             (*)
    ``M(a, b) = r_2 int_a^b |u - a|^(1-r_2) |u|^(r_2-1) du``                          (the derivative of
                                                                                  (39)'s integral in a).

(V2 is C^1: dW/df = sig^p(xi), dW/da = -p M, both continuous, so (*) is the classical
derivative along every solution.)  dV1/dt = e_v.Omega_e holds off the unit sphere too.

Homogeneity.  (a, b) -> (lam a, lam b), i.e. e_v -> lam e_v, Omega_e -> lam^(r_2) Omega_e,
scales every term of (*) by lam^(1+r_2) except through e0 and e_v x Omega_e.  Write a state
with y = (a, xi) != 0 as lam y^ with y^ on the "sphere" ``S = {max(|a|_inf, |xi|_inf) = 1}``,
``t = |e_v| = sin(theta)``, e0 = cos(theta), theta in [0, pi], and ``n = e_v/|e_v| = -a/|a|``.  Then

    dV2/dt = lam^(1+r_2) G,   G = A + B cos(theta) + C_n sin(theta),
    ``A = e^.W^ - beta_2 sum|xi^_j|^(1+r_2)``,  B = (p c/2) sum M^_j W^_j,  C_n = (p c/2) n.(W^ x M^),

(e^ = -a^/c, W^ = sig^(r_2)(b^), M^ = M(a^, b^)).  For every y^ on S every theta in (0, pi)
is a state (``lam = t/|e^|`` is free) and every state but the two equilibria (e_v, Omega_e) = 0
is one of these, so dV2/dt < 0 off the equilibria if (and, up to the closure in theta, only
if) sup_theta G = A + sqrt(B^2 + max(C_n, 0)^2) < 0 on S.  The
unbounded domain becomes the compact 5-dimensional S (12 faces of a 6-cube) with no
neighbourhood of the origin cut out.  Where a box of S contains a = 0 the direction n is
unknown and n.v is bounded by ``|v|`` (the limit Omega_e -> infinity, where e_v is arbitrary).
G is invariant under the 24 rotations among the signed permutations of the axes (sig and M
are odd, a x b is equivariant under rotations; tested), so two faces suffice: a_1 = 1 with
(a_2, a_3) in [0, 1]^2 and xi_1 = 1 with (xi_2, xi_3) in [0, 1]^2.  ``check="eq48"`` proves
the residual of (48) instead: A gets ``+ sum|e^_j|^(1+r_2) + sum|xi^_j|^(1+r_2)``.

Soundness.  The arithmetic is :mod:`quadsym_analysis.interval` (numpy intervals rounded
outward after every operation; libm powers widened by 1e-13 relative).  M has
no elementary form: M(a, b) = a m1(b/a) = b m2(a/b) with m1(x) = M(1, x) increasing and
m2(y) = M(y, 1) decreasing on [-1, 1] (dM/db >= 0, dM/da <= 0), tabulated at 2^k + 1 nodes
with arb balls (python-flint: hypergeometric 2F1 and incomplete beta, closed forms of
:func:`m_arb`), so every enclosure of M is a pair of table entries at corners chosen by
monotonicity (:func:`m_box`).  The enclosures are
tested against arb at random points (tests/test_analysis_interval.py); the prover decides a box
only on an upper bound < 0 (proved) or on a lower bound > 0 at its centre (a counterexample).
"""
import time
import zipfile
from functools import lru_cache

import numpy as np

from .attitude_lyapunov import exponents
from .interval import POW_ABS, POW_REL, Iv, branch_and_bound, check_boxes
from .verdicts import INTERVAL_CHECKS

#: What :func:`interval_check` can prove: dV2/dt < 0, or the residual of (48) < 0.
CHECKS = INTERVAL_CHECKS
#: Statements of what each check proves.
STATEMENTS = {
    "dV2": "dV2/dt < 0",
    "eq48": "dV2/dt + sum|e_j|^(1+r_2) + sum|xi_j|^(1+r_2) < 0 (48)",
    "eq52_e0_nonneg": "dV2/dt + rho^(-(1+r_2)/2) V2^((1+r_2)/2) < 0 (52) where e0 >= 0, through the "
                      "bound V2 <= lam^2 (2|e^|^2 + sum_j W^_j) (V1 <= 2|e_v|^2 on e0 >= 0)",
}
#: How the enclosure is evaluated: compiled C (default) or numpy intervals (the reference).
ENGINES = ("c", "numpy")
#: Bits of the arb precision used for the tables and constants.
ARB_PREC = 96
_DN, _UP = -np.inf, np.inf


# ---- M(a, b): closed forms in arb, monotone tables -------------------------------------

def m_arb(a, b, r):
    """``M(a, b) = r_2 int_a^b |u - a|^(1-r_2) |u|^(r_2-1) du`` as an arb ball (a, b floats, exact).

    With b >= a (else M(a, b) = -M(-a, -b)), L = b - a, p' = 1 - r_2, q = r_2 - 1:
    a > 0: r_2 a^q L^(p'+1)/(p'+1) 2F1(-q, p'+1; p'+2; -L/a);  a = 0: r_2 b;
    a < 0, b <= 0: ``r_2 |a| B(L/|a|; p'+1, q+1)``;
    a < 0 < b: ``r_2 (|a| B(p'+1, q+1) + |a|^p' b^(q+1)/(q+1) 2F1(-p', q+1; q+2; -b/|a|))``.

    Parameters
    ----------
    a : float
        Lower limit a = sig^(1/r_2)(f*) of the integral ((rad/s)^(1/r_2)).
    b : float
        Upper limit b = sig^(1/r_2)(Omega_e,j) ((rad/s)^(1/r_2)).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).

    Returns
    -------
    flint.arb
        A ball containing M(a, b), at :data:`ARB_PREC` bits.
    """
    a, b = float(a), float(b)
    if b < a:
        return -m_arb(-a, -b, r)
    return kernel_arb(a, b, r, "M")


def kernel_arb(a, b, r, which):
    """``r_2 int_a^b (u - a)^p' |u|^(r_2-1) du`` for b >= a, as an arb ball (a, b floats, exact).

    ``which="M"``: p' = 1 - r_2, M of (*) (:func:`m_arb`); ``"W"``: p' = 2 - r_2, the
    integral W of (39) (:func:`quadsym_analysis.attitude_region.w_arb`).  With L = b - a,
    q = r_2 - 1 and s = p' + q + 1: a > 0: r_2 a^q L^(p'+1)/(p'+1) 2F1(-q, p'+1; p'+2; -L/a);
    a = 0: r_2 b^s / s; a < 0, b <= 0: ``r_2 |a|^s B(L/|a|; p'+1, q+1)``; a < 0 < b:
    ``r_2 (|a|^s B(p'+1, q+1) + |a|^p' b^(q+1)/(q+1) 2F1(-p', q+1; q+2; -b/|a|))``.

    Parameters
    ----------
    a, b : float
        Limits, b >= a (dimensionless).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    which : {"M", "W"}
        The integral: p' = 1 - r_2 (M) or 2 - r_2 (W).

    Returns
    -------
    flint.arb
        A ball containing the integral, at :data:`ARB_PREC` bits.
    """
    from flint import arb, ctx
    old, ctx.prec = ctx.prec, ARB_PREC
    try:
        a, b = float(a), float(b)
        if b < a:
            raise ValueError(f"kernel_arb: b = {b!r} must be >= a = {a!r}")
        if which not in ("M", "W"):
            raise ValueError(f"kernel_arb: which = {which!r} must be 'M' or 'W'")
        r2 = 1 + arb(float(r))
        pp = (1 - r2) if which == "M" else (2 - r2)
        q = r2 - 1
        s = pp + q + 1
        A, B, L = arb(a), arb(b), arb(b) - arb(a)
        if a > 0:
            return r2 * A ** q * L ** (pp + 1) / (pp + 1) * (-L / A).hypgeom_2f1(-q, pp + 1, pp + 2)
        if a == 0:
            return r2 * B ** s / s if b > 0 else arb(0)
        Aa = -A
        if b <= 0:
            return r2 * Aa ** s * (L / Aa).beta_lower(pp + 1, q + 1)
        full = arb(1).beta_lower(pp + 1, q + 1)
        return r2 * (Aa ** s * full + Aa ** pp * B ** (q + 1) / (q + 1) * (-B / Aa).hypgeom_2f1(-pp, q + 1, q + 2))
    finally:
        ctx.prec = old


def _bounds(x):
    """Floats lo <= x <= hi of an arb ball."""
    lo = np.nextafter(np.nextafter(float(x.lower()), _DN), _DN)
    hi = np.nextafter(np.nextafter(float(x.upper()), _UP), _UP)
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ArithmeticError(f"arb ball {x} has no finite bounds")
    return lo, hi


#: Format of the tables kept on disk (``<cache>/m_tables/``); bump when m_arb changes.
TABLE_FORMAT = 1


def _table_file(kind, r, bits):
    from quadsym.native import cache_dir
    return cache_dir() / "m_tables" / f"{kind}_r{float(r).hex()}_b{int(bits)}_p{ARB_PREC}_v{TABLE_FORMAT}.npz"


def _digest(arrays):
    import hashlib
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a, dtype="<f8").tobytes())
    return h.hexdigest()


def _load_tables(path):
    """The tables stored at ``path`` if the file is whole (its SHA-256 matches), else None."""
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = tuple(np.array(z[k]) for k in ("x", "m1l", "m1h", "m2l", "m2h"))
            ok = str(z["sha256"]) == _digest(arrays)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile):
        return None
    return arrays if ok else None


def _store_tables(path, arrays):
    """Write the tables atomically (a temporary file renamed into place); never raises."""
    import os
    import tempfile
    from quadsym.leftovers import owner_tag
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".tmp-{owner_tag()}-", suffix=".npz")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **dict(zip(("x", "m1l", "m1h", "m2l", "m2h"), arrays)), sha256=_digest(arrays))
        os.replace(tmp, path)
    except OSError:
        try:
            os.unlink(tmp)
        except (OSError, UnboundLocalError):
            pass


@lru_cache(maxsize=8)
def m_tables(r, bits=12):
    """Nodes x_k = -1 + 2k/2^bits and bounds of m1(x_k) = M(1, x_k), m2(x_k) = M(x_k, 1).

    Returns (nodes, m1_lo, m1_hi, m2_lo, m2_hi), numpy arrays of length 2^bits + 1.  The
    arb evaluations (about 0.15 ms each) are done once per (r, bits) and kept in the
    build cache (``<cache>/m_tables/``, :func:`quadsym.native.cache_dir`), each file with
    the SHA-256 of its arrays; a file that does not match is recomputed.

    Parameters
    ----------
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    bits : int
        The tables have 2^bits + 1 nodes on [-1, 1].

    Returns
    -------
    tuple of numpy.ndarray
        (nodes, m1_lo, m1_hi, m2_lo, m2_hi).
    """
    return cached_tables("m", r, bits, lambda xk: _bounds(m_arb(1.0, xk, r)),
                         lambda xk: _bounds(m_arb(xk, 1.0, r)))


def cached_tables(kind, r, bits, first, second):
    """Nodes x_k = -1 + 2k/2^bits and the bounds ``first(x_k)``, ``second(x_k)`` (each (lo, hi)).

    Computed once per (kind, r, bits) and kept in ``<cache>/m_tables/`` with the SHA-256
    of the arrays (a file that does not match is recomputed; writes are atomic).

    Parameters
    ----------
    kind : str
        Name of the tables in the file name ("m": M, "w": W of (39)).
    r : float
        Exponent r of Theorem 2 (dimensionless).
    bits : int
        2^bits + 1 nodes on [-1, 1].
    first, second : callable
        ``f(x_k) -> (lo, hi)`` floats.

    Returns
    -------
    tuple of numpy.ndarray
        (nodes, first_lo, first_hi, second_lo, second_hi).
    """
    path = _table_file(kind, r, bits)
    hit = _load_tables(path)
    n = 2 ** int(bits)
    x = -1.0 + 2.0 * np.arange(n + 1) / n          # exact: n is a power of 2
    if hit is not None and np.array_equal(hit[0], x):
        return hit
    t1 = np.array([first(xk) for xk in x])
    t2 = np.array([second(xk) for xk in x])
    out = (x, t1[:, 0], t1[:, 1], t2[:, 0], t2[:, 1])
    _store_tables(path, out)
    return out


def table_brackets(a, b, x):
    """The table nodes around the ratio of each point, for a function F homogeneous in (a, b).

    F(a, b) = a^k f1(b/a) where ``|b| <= |a|`` (a != 0), else b^k f2(a/b) (b != 0); f1, f2 are
    tabulated at the nodes ``x`` on [-1, 1].  For each of the two cases yields ``(use, den,
    k_lo, k_hi, first)``: the points it covers, the denominator, node indices with
    x[k_lo] <= ratio <= x[k_hi] for the exact ratio (the float ratio is widened by one ulp),
    and ``first`` (the f1 table).  Points with a = b = 0 are in neither.  Shared by M
    (:func:`m_point`) and W (:func:`quadsym_analysis.attitude_region.w_point`).

    Parameters
    ----------
    a, b : array_like
        The points, broadcast together (dimensionless).
    x : numpy.ndarray
        The nodes -1 + 2k/n, k = 0..n.

    Yields
    ------
    tuple
        (use, den, k_lo, k_hi, first) as above (arrays of the broadcast shape, and a bool).
    """
    n = x.size - 1
    a, b = np.broadcast_arrays(np.asarray(a, float), np.asarray(b, float))
    use1 = (np.abs(b) <= np.abs(a)) & (a != 0)
    use2 = ~use1 & (b != 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        for use, num, den, first in ((use1, b, a, True), (use2, a, b, False)):
            ratio = np.where(use, num / np.where(use, den, 1.0), 0.0)   # |ratio| <= 1
            rl, rh = np.nextafter(ratio, _DN), np.nextafter(ratio, _UP)  # the true ratio is between
            k_lo = np.clip(np.floor((rl + 1.0) * (n / 2)).astype(int), 0, n)
            k_lo = np.where(x[k_lo] > rl, np.maximum(k_lo - 1, 0), k_lo)   # now x[k_lo] <= ratio
            k_hi = np.clip(np.ceil((rh + 1.0) * (n / 2)).astype(int), 0, n)
            k_hi = np.where(x[k_hi] < rh, np.minimum(k_hi + 1, n), k_hi)   # now x[k_hi] >= ratio
            yield use, den, k_lo, k_hi, first


def m_point(a, b, tables):
    """Bounds (lo, hi) of M(a, b) at float points (arrays) from :func:`m_tables`.

    Parameters
    ----------
    a, b : array_like
        Limits of M(a, b) (dimensionless, scaled to S), broadcast together.
    tables : tuple of numpy.ndarray
        The tables of :func:`m_tables` for the same r.

    Returns
    -------
    tuple of numpy.ndarray
        (lo, hi) with lo <= M(a, b) <= hi.
    """
    x, m1l, m1h, m2l, m2h = tables
    lo, hi = np.zeros(np.broadcast(a, b).shape), np.zeros(np.broadcast(a, b).shape)
    for use, den, k_lo, k_hi, first in table_brackets(a, b, x):
        tl, th = (m1l, m1h) if first else (m2l, m2h)
        m_lo, m_hi = (tl[k_lo], th[k_hi]) if first else (tl[k_hi], th[k_lo])   # m1 up, m2 down
        v = Iv(den) * Iv(m_lo, m_hi)                            # M = den * m(ratio)
        lo, hi = np.where(use, v.lo, lo), np.where(use, v.hi, hi)
    return lo, hi


def m_box(a, b, xi, tables):
    """Enclosure of M(a, a + xi) over a box of (a, xi) (b = a + xi its exact range).

    Always: M increases in b and decreases in a, and sign(M) = sign(xi).  Sharper, with
    ``M = r_2 int_0^xi (|v| / |a + v|)^(1-r_2) dv``: for xi >= 0 it decreases in a on a >= 0 and
    increases in a on a <= -xi; for xi <= 0 the mirror images (M(-a, -xi) = -M(a, xi)).

    Parameters
    ----------
    a : Iv
        Ranges of a = -beta_1^(1/r_2) e_j on the boxes (dimensionless, scaled to S).
    b : Iv
        An enclosure of b = a + xi on the same boxes.
    xi : Iv
        Ranges of xi_j of eq. (38) on the boxes (dimensionless, scaled to S).
    tables : tuple of numpy.ndarray
        The tables of :func:`m_tables` for the same r.

    Returns
    -------
    Iv
        An enclosure of M(a, a + xi) on each box.
    """
    lo = m_point(a.hi, b.lo, tables)[0]
    hi = m_point(a.lo, b.hi, tables)[1]
    cases = (  # (where, a for the lower end, xi for the lower end, a for the upper, xi for the upper)
        ((xi.lo >= 0) & (a.lo >= 0), a.hi, xi.lo, a.lo, xi.hi),
        ((xi.lo >= 0) & (a.hi <= -xi.hi), a.lo, xi.lo, a.hi, xi.hi),
        ((xi.hi <= 0) & (a.hi <= 0), a.hi, xi.lo, a.lo, xi.hi),
        ((xi.hi <= 0) & (a.lo >= -xi.lo), a.lo, xi.lo, a.hi, xi.hi),
    )
    for where, al, xl, ah, xh in cases:
        if where.any():
            # b = a + xi at the corner, enclosed; M is monotone in b, so take the safe end
            bl, bh = Iv(al) + Iv(xl), Iv(ah) + Iv(xh)
            lo = np.where(where, np.maximum(lo, m_point(al, bl.lo, tables)[0]), lo)
            hi = np.where(where, np.minimum(hi, m_point(ah, bh.hi, tables)[1]), hi)
    lo = np.where(xi.lo >= 0, np.maximum(lo, 0.0), lo)
    hi = np.where(xi.hi <= 0, np.minimum(hi, 0.0), hi)
    return Iv(lo, hi)


# ---- sup over theta of G on boxes of the sphere ----------------------------------------

@lru_cache(maxsize=32)
def constants(beta_1, beta_2, r, check):
    """Interval constants (1/c, p c/2, beta_2 - k, k) with c = beta_1^(1/r_2), k = 1 for eq48.

    Parameters
    ----------
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    check : {"dV2", "eq48", "eq52_e0_nonneg"}
        The checked quantity: dV2/dt (k = 0), the residual of (48) (k = 1), or the bound of
        (52)'s residual (dV2/dt plus rho^-kappa (2|e|^2 + sum W)^kappa, k = 0).

    Returns
    -------
    dict
        ``inv_c``, ``half_pc``, ``beta_2_k`` (:class:`Iv`), ``k`` (float); for (52) also
        ``rhok_hi`` (rho^-kappa rounded up) and ``kappa``.
    """
    from flint import arb, ctx
    old, ctx.prec = ctx.prec, ARB_PREC
    try:
        r2 = 1 + arb(float(r))
        c = arb(float(beta_1)) ** (1 / r2)
        k = 1.0 if check == "eq48" else 0.0
        out = dict(inv_c=Iv(*_bounds(1 / c)), half_pc=Iv(*_bounds((2 - r2) * c / 2)),
                   beta_2_k=Iv(*_bounds(arb(float(beta_2)) - k)), k=k, eq52=check == "eq52_e0_nonneg")
        if out["eq52"]:
            from .attitude_lyapunov import rho
            kappa = (1.0 + (1.0 + float(r))) / 2.0
            out.update(kappa=kappa, rhok_hi=_bounds(arb(float(rho(r))) ** (-arb(kappa)))[1])
        return out
    finally:
        ctx.prec = old


def _axis_terms(a, xi, k, r2, tables, s):
    """Per-axis A_j + s B_j (s = +-1) on boxes of (a_j, xi_j): W (e + s K M) - (beta_2 - k)|xi|^(1+r_2) + k|e|^(1+r_2)."""
    b = a + xi
    e = -(a * k["inv_c"])
    f = b.sig_pow(r2) * (e + (s * k["half_pc"]) * m_box(a, b, xi, tables)) - k["beta_2_k"] * xi.abs_pow(1 + r2)
    return f + e.abs_pow(1 + r2) if k["k"] else f


def _refined_sum(lo, hi, k, r2, tables, s, m):
    """Upper bound of sum_j (A_j + s B_j) over boxes, each (a_j, xi_j) split into m x m sub-boxes.

    The sum is separable, so refining each axis's 2-d box costs 3 m^2 small evaluations
    instead of the m^5 boxes the branch and bound would need; adjacent sub-boxes share their
    float end points, so they cover the box.
    """
    total = 0.0
    for j in range(3):
        ga = [lo[:, j] + (hi[:, j] - lo[:, j]) * (i / m) for i in range(m)] + [hi[:, j]]
        gx = [lo[:, 3 + j] + (hi[:, 3 + j] - lo[:, 3 + j]) * (i / m) for i in range(m)] + [hi[:, 3 + j]]
        A = Iv(np.concatenate(ga[:-1]), np.concatenate(ga[1:]))
        X = Iv(np.concatenate(gx[:-1]), np.concatenate(gx[1:]))
        n = len(lo)
        ia, ix = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
        rows = (ia.reshape(-1, 1) * n + np.arange(n)).reshape(-1)
        cols = (ix.reshape(-1, 1) * n + np.arange(n)).reshape(-1)
        f = _axis_terms(A[rows], X[cols], k, r2, tables, s).hi.reshape(m * m, n)
        total = np.nextafter(total + f.max(axis=0), _UP)
    return total


def sup_g(lo, hi, beta_1, beta_2, r, check="dV2", tables=None, parts=False, refine=3):
    """Interval of sup_theta G over boxes [lo, hi] of (a_1..3, xi_1..3) (arrays (N, 6)).

    G is dV2/dt / lam^(1+r_2) (module docstring); with ``check="eq48"`` the residual of (48)
    the same way.  Returns an :class:`Iv` of shape (N,).  Where the plain enclosure
    A + sqrt(B^2 + max(C, 0)^2) does not decide the sign and B keeps one sign s, the upper
    bound is also taken as sum_j (A_j + s B_j) (each axis refined ``refine`` x ``refine``,
    :func:`_refined_sum`) + C+^2 / (sqrt(B_min^2 + C+^2) + B_min), ``B_min = min |B|``: the same
    sup written as ``(A + |B|) + (sqrt(B^2 + C+^2) - |B|)``; 0 or 1 turns this off.

    Parameters
    ----------
    lo, hi : array_like
        Corners of the boxes of (a_1..3, xi_1..3) on S, (N, 6) (dimensionless).
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    beta_2 : float
        Attitude gain beta_2 of eqs. (32), (47) (1/s for r = 0).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).
    check : {"dV2", "eq48"}
        Enclose dV2/dt, or the residual of (48).
    tables : tuple of numpy.ndarray or None
        The tables of :func:`m_tables`; None builds them at 12 bits.
    parts : bool
        Return the parts A, B, C, M, W, e instead of the enclosure of the sup.
    refine : int
        Sub-boxes per side in the separable bound; 0 or 1 turns it off.

    Returns
    -------
    Iv or dict
        The enclosure of sup_theta G, shape (N,); with ``parts`` a dict of :class:`Iv`
        ``A``, ``B``, ``C``, ``M``, ``W``, ``e``.

    Raises
    ------
    ValueError
        If ``check`` is unknown or the boxes are invalid.
    """
    r2, _ = exponents(r)
    tables = m_tables(float(r)) if tables is None else tables
    if check not in CHECKS:
        raise ValueError(f"check = {check!r} must be one of {CHECKS}")
    k = constants(float(beta_1), float(beta_2), float(r), check)
    lo, hi = check_boxes(lo, hi, 6)
    a, xi = Iv(lo[:, :3], hi[:, :3]), Iv(lo[:, 3:], hi[:, 3:])
    b = a + xi
    e = -(a * k["inv_c"])
    W = b.sig_pow(r2)
    M = m_box(a, b, xi, tables)
    ew, mw = e * W, M * W
    A = ew[:, 0] + ew[:, 1] + ew[:, 2]
    px = xi.abs_pow(1 + r2)
    A = A - k["beta_2_k"] * (px[:, 0] + px[:, 1] + px[:, 2])
    if k["k"]:
        pe = e.abs_pow(1 + r2)
        A = A + (pe[:, 0] + pe[:, 1] + pe[:, 2])
    B = k["half_pc"] * (mw[:, 0] + mw[:, 1] + mw[:, 2])
    v = [W[:, 1] * M[:, 2] - W[:, 2] * M[:, 1], W[:, 2] * M[:, 0] - W[:, 0] * M[:, 2],
         W[:, 0] * M[:, 1] - W[:, 1] * M[:, 0]]                                 # W x M
    vn = (v[0].sqr() + v[1].sqr() + v[2].sqr()).nonneg().sqrt().hi                       # >= |W x M|
    na = (a[:, 0].sqr() + a[:, 1].sqr() + a[:, 2].sqr())
    known = na.lo > 0                                                            # 0 not in a
    na = Iv(np.where(known, na.lo, 1.0), np.where(known, na.hi, 1.0)).nonneg().sqrt().recip_positive()
    nv = -(na * (a[:, 0] * v[0] + a[:, 1] * v[1] + a[:, 2] * v[2]))              # n.(W x M)
    cn = Iv(np.where(known, np.maximum(nv.lo, -vn), -vn), np.where(known, np.minimum(nv.hi, vn), vn))
    C = k["half_pc"] * cn
    S = (B.sqr() + C.pos().sqr()).nonneg().sqrt()
    if parts:
        return dict(A=A, B=B, C=C, M=M, W=W, e=e)
    G = A + S
    if refine and int(refine) > 1:
        cp = np.maximum(C.hi, 0.0)
        for sgn, bmin, ok in ((1.0, B.lo, B.lo >= 0), (-1.0, -B.hi, B.hi <= 0)):
            rows = np.nonzero(ok & ~(G.hi < 0))[0]
            if rows.size:
                ref = _refined_sum(lo[rows], hi[rows], k, r2, tables, sgn, int(refine))
                # C+^2 / (sqrt(B_min^2 + C+^2) + B_min): a few roundings, covered by 1e-14 relative
                den = (np.sqrt(bmin[rows] ** 2 + cp[rows] ** 2) + bmin[rows]) * (1 - 1e-14)
                with np.errstate(divide="ignore", invalid="ignore"):
                    extra = np.where(den > 0, cp[rows] ** 2 * (1 + 1e-14) / den, cp[rows])
                up = np.nextafter(ref + np.nextafter(extra, _UP), _UP)
                G.hi[rows] = np.minimum(G.hi[rows], up)
    if k["eq52"]:                  # V2 <= lam^2 (2|e^|^2 + sum W^) on e0 >= 0
        from .attitude_region import w_box, w_tables
        wt = w_tables(float(r))
        u = np.zeros(len(lo))
        for j in range(3):
            u = np.nextafter(u + np.nextafter(2.0 * e[:, j].sqr().hi, _UP)
                             + w_box(a.lo[:, j], a.hi[:, j], b.lo[:, j], b.hi[:, j], wt)[1], _UP)
        term = k["rhok_hi"] * (u ** k["kappa"] * (1 + POW_REL) + POW_ABS) * (1 + 1e-15)
        G = Iv(G.lo, np.nextafter(G.hi + term, _UP))
    return G


# ---- the sphere --------------------------------------------------------------------------

def sphere_faces():
    """Root boxes (lo, hi) of ``S = {max(|a|_inf, |xi|_inf) = 1}`` up to the 24 rotations of the axes.

    a_1 = 1 with (a_2, a_3) in [0, 1]^2 and xi_1 = 1 with (xi_2, xi_3) in [0, 1]^2: a rotation
    takes any face to a_1 = 1 or xi_1 = 1, and the quarter turns about axis 1 take (a_2, a_3)
    (resp. (xi_2, xi_3)) into the quadrant [0, 1]^2.

    Returns
    -------
    tuple of numpy.ndarray
        (lo, hi), each (2, 6): the two root boxes.
    """
    lo, hi = -np.ones((2, 6)), np.ones((2, 6))
    lo[0, 0] = 1.0
    lo[0, 1:3] = 0.0
    lo[1, 3] = 1.0
    lo[1, 4:6] = 0.0
    return lo, hi


# ---- the check of the attitude proof ---------------------------------------------------------


def sphere_to_state(y, theta, beta_1, r):
    """The state X = (e0, e_v, Omega_e) (rad/s) of a point y = (a, xi) of S and theta in [0, pi].

    e_v = sin(theta) n with ``n = -a/|a|``, e0 = cos(theta), ``lam = |e_v|/|e^|``, Omega_e =
    lam^(r_2) sig^(r_2)(a + xi).  With a = 0 (e_v = 0), lam = 1.

    Parameters
    ----------
    y : array_like
        Point (a_1..3, xi_1..3) of S (dimensionless).
    theta : float
        Angle with e0 = cos(theta), ``|e_v| = sin(theta)``, in [0, pi] (rad).
    beta_1 : float
        Attitude gain beta_1 of eqs. (32), (36) (1/s).
    r : float
        Exponent r of Theorem 2, in (-1/2, 0) (dimensionless).

    Returns
    -------
    numpy.ndarray
        The 7-vector (e0, e1, e2, e3, Omega_e1, Omega_e2, Omega_e3), Omega_e in rad/s.
    """
    r2, _ = exponents(r)
    y = np.asarray(y, float)
    a, xi = y[:3], y[3:]
    c = float(beta_1) ** (1.0 / r2)
    na = np.linalg.norm(a)
    t = np.sin(theta)
    ev = -t * a / na if na > 0 else np.zeros(3)
    lam = t / (na / c) if na > 0 and t > 0 else 1.0
    b = lam * (a + xi)
    return np.concatenate([[np.cos(theta)], ev, np.sign(b) * np.abs(b) ** r2])


def _witness(point, beta_1, beta_2, r, check, tables):
    """A concrete state where the checked quantity is > 0, from a counterexample point of S.

    G(theta) = A + B cos(theta) + C sin(theta) at the point's midpoint values; theta is its
    maximiser on a grid of (0, pi), or, when that is at an end (a limit state with e_v = 0),
    the largest theta with G(theta) >= G_max / 2 (a state with ``|e_v| = sin(theta) > 0``).  At
    a = 0 the state has e_v = 0, so theta is 0 or pi.
    """
    y = np.asarray(point, float)
    P = sup_g(y, y, beta_1, beta_2, r, check, tables, parts=True)
    A, B, C = (0.5 * (P[k].lo + P[k].hi)[0] for k in ("A", "B", "C"))
    if not np.any(y[:3]):                           # a = 0: e_v = 0, only theta = 0 or pi
        th = np.array([0.0 if B >= 0 else np.pi])
        C = 0.0
    else:
        th = np.linspace(0.0, np.pi, 2001)[1:-1]
    g = A + B * np.cos(th) + C * np.sin(th)
    k = int(np.argmax(g))
    if th.size > 1 and k in (0, th.size - 1) and g[k] > 0:
        good = np.nonzero(g >= 0.5 * g[k])[0]
        k = int(good.max() if k == 0 else good.min())
    theta = float(th[k])
    return dict(sphere_point=y.tolist(), theta=theta, G_at_theta=float(g[k]),
                state=dict(zip(("e0", "e1", "e2", "e3", "We1", "We2", "We3"),
                               map(float, sphere_to_state(y, theta, beta_1, r)))))


def interval_check(beta_1, beta_2, r, check="dV2", budget_s=120.0, max_boxes=10 ** 8, max_depth=60,
                   table_bits=12, margin=0.0, refine=3, progress=None, engine="c", threads=None):
    """Prove dV2/dt < 0 (``check="dV2"``) or (48) (``"eq48"``) on the whole state space, or say how far it got.

    Parameters
    ----------
    beta_1, beta_2 : float
        Gains of (32), 1/s (for r = 0); beta_1 > 0, beta_2 > 0.
    r : float
        Exponent of (32), in (-1/2, 0).
    check : "dV2" or "eq48"
        dV2/dt < 0, or the residual of (48) < 0, at every state except the equilibria.
    budget_s : float
        Wall-clock budget of the branch and bound, seconds (> 0).
    max_boxes : int
        Budget in evaluated boxes (>= 1).
    max_depth : int
        Bisections of a root box after which a box is given up (undecided), >= 1.
    table_bits : int
        The tables of M have 2^table_bits + 1 nodes (6..18).
    refine : int
        Sub-boxes per side of each axis's (a_j, xi_j) box in the separable bound (1..8; 1: off).
    margin : float
        Prove sup_theta G <= -margin on S (>= 0; dimensionless), i.e. dV2/dt <= -margin
        N^(1+r_2) with ``N = max(|a|_inf, |xi|_inf)`` the homogeneous norm; 0: strict negativity.
    progress : callable, optional
        Receives a progress line about every 2 s.
    engine : {"c", "numpy"}
        Evaluate the enclosure and the split rule compiled
        (:mod:`quadsym_analysis.attitude_interval_c`, the default; threads on every core) or
        with the numpy intervals of :func:`sup_g` (the reference).
    threads : int or None
        Threads of the compiled engine (None: every core).

    Returns
    -------
    dict
        The ``interval_check`` block of lyapunov.json (docs/analysis.md).
    """
    for name, v in (("beta_1", beta_1), ("beta_2", beta_2), ("budget_s", budget_s)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"{name} = {v!r} must be a finite number > 0")
    if not -0.5 < float(r) < 0.0:
        raise ValueError(f"r = {r!r} must be in (-1/2, 0): the finite-time exponents of Theorem 2")
    if check not in CHECKS:
        raise ValueError(f"check = {check!r} must be one of {CHECKS}")
    if int(max_boxes) < 1 or int(max_depth) < 1:
        raise ValueError(f"max_boxes = {max_boxes!r} and max_depth = {max_depth!r} must be >= 1")
    if not (np.isfinite(margin) and margin >= 0):
        raise ValueError(f"margin = {margin!r} must be a finite number >= 0")
    if not 1 <= int(refine) <= 8:
        raise ValueError(f"refine = {refine!r} must be in 1..8")
    if not 6 <= int(table_bits) <= 18:
        raise ValueError(f"table_bits = {table_bits!r} must be in 6..18")
    if engine not in ENGINES:
        raise ValueError(f"engine = {engine!r} must be one of {ENGINES}")
    t0 = time.perf_counter()
    tables = m_tables(float(r), int(table_bits))
    b1, b2, r = float(beta_1), float(beta_2), float(r)
    lo, hi = sphere_faces()
    split_fn = compiled = None
    if engine == "c":
        from .attitude_interval_c import CompiledEnclosure
        compiled = CompiledEnclosure(constants(b1, b2, r, check), r, tables, int(refine), float(margin),
                                     threads=threads)
        enclose, split_fn = compiled.enclose, compiled.split
    else:
        def enclose(l, h):
            return sup_g(l, h, b1, b2, r, check, tables, refine=int(refine)) + float(margin)
    try:
        res = branch_and_bound(enclose, lo, hi, budget_s=budget_s, max_boxes=int(max_boxes),
                               max_depth=int(max_depth), progress=progress, split_fn=split_fn)
    finally:
        if compiled is not None:
            compiled.close()
    cex = [_witness(c["point"], b1, b2, r, check, tables) | dict(lower_bound=c["lower_bound"])
           for c in res["counterexamples"][:3]]
    bound_fails = None
    if check == "eq52_e0_nonneg" and cex:      # a point where the sufficient bound fails is no
        bound_fails, cex = cex[0], []            # counterexample of (52) itself
    return dict(
        beta_1=b1, beta_2=b2, r=r, check=check,
        statement=STATEMENTS[check] + " at every state (e in S^3, Omega_e in R^3) except the equilibria e_v = 0, Omega_e = 0",
        domain=dict(sphere="max(|a|_inf, |xi|_inf) = 1, a = -beta_1^(1/r_2) e_v, xi of (38)",
                    faces="a_1 = 1, (a_2, a_3) in [0, 1]^2; xi_1 = 1, (xi_2, xi_3) in [0, 1]^2 "
                          "(the 12 faces up to the 24 rotations of the axes)",
                    theta="e0 = cos(theta), |e_v| = sin(theta), sup over theta in [0, pi] in closed form",
                    excluded="nothing but the equilibria (homogeneity: dV2/dt = lam^(1+r_2) G on rays)"),
        proved=res["proved"], coverage=res["coverage"], boxes_proved=res["boxes_proved"],
        boxes_undecided=res["boxes_undecided"], boxes_evaluated=res["boxes_evaluated"],
        max_depth=res["max_depth"], boxes_at_max_depth=res["at_max_depth"],
        non_finite=res["non_finite"], margin=float(margin),
        certified_sup=(None if res["certified_sup"] is None else res["certified_sup"] - float(margin)),
        max_centre_value=(None if res["max_centre_value"] is None else res["max_centre_value"] - float(margin)),
        counterexample=cex[0] if cex else None, sufficient_bound_fails_at=bound_fails,
        undecided_hull=res.get("undecided_hull"),
        budget_s=float(budget_s), seconds=time.perf_counter() - t0, table_bits=int(table_bits),
        refine=int(refine), engine=engine,
        arithmetic=(("compiled C, every operation rounded outward by >= 2 ulps" if engine == "c" else
                     "numpy intervals rounded outward by nextafter") + f"; libm pow widened by "
                    f"{POW_REL:g} relative; M from arb (python-flint) tables by monotonicity"))
