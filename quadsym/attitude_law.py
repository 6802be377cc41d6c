"""Which quaternion error the attitude torque (32) is fed: eq. (29) as printed, or a
sign-invariant hybrid error (``ControllerConfig.attitude_law``).

q and -q are the same attitude, but (29) is linear in q: fed -q, (32) gets -e_v and
pushes the other way round.  A flight stack's estimator may hand out either sign (a
canonical q0 >= 0 output flips when the attitude passes half a turn from the identity;
a filter reset can flip it at any time), so the paper's law is not a function of the
attitude alone (the quaternion sign ambiguity; docs/attitude_law.md has the measured
consequences).

``"paper"``
    e = e(q_track, q) of (29); the memory slots ``zq0..zq3`` stay 0.
``"hybrid"``
    Two memory-based steps, after Mayhew, Sanfelice & Teel:

    1. *path lifting* ("On path-lifting mechanisms and unwinding in quaternion-based
       attitude control", IEEE TAC 58(5), 2013): of q and -q take the representative
       xi closest to the previous sample's quaternion zeta_{k-1} (xi = sign(zeta_{k-1}.q) q),
       so whatever sign the estimator hands out, xi is the same (the attitude cannot turn
       by half a turn in one sample: that would take pi / h = 3142 rad/s at 1 kHz);
    2. *hysteretic sign* ("Quaternion-based hybrid control for robust global attitude
       tracking", IEEE TAC 56(11), 2011): h in {-1, +1} with h e0 >= -delta on the flow
       set and a jump h -> -h when h e0 < -delta; e = h e(q_track, xi), so the torque
       turns the short way round (no unwinding) except inside the band ``|e0| <= delta``,
       where it keeps its previous direction (no chattering under noise).

    The two memories are one: zeta = h xi (4 numbers, ``zq0..zq3``), since h e(q_t, xi) =
    e(q_t, h xi).  So the law is e = e(q_track, zeta_k) with zeta_k = +-xi chosen such that
    e0(q_track, zeta_k) >= -delta.  Zero memory (reset) means "no previous sample": the
    first sample takes xi = q and band 0, i.e. h = sign(e0) (+1 at e0 = 0).

Why both steps: a hysteresis on the measured q alone is invariant to the sign only
outside the band (a flip inside it reverses the torque), and a canonical q0 >= 0 output
defeats it entirely near half a turn (e0 never goes below -delta, the estimator's
discontinuous choice of sign *is* the memoryless sign(e0) law the hysteresis is there to
avoid).  With the lifting, the torque does not depend on the measured sign at all after
the first sample.
"""
import casadi as ca

from .params import ATTITUDE_LAWS, ParameterError
from .quaternion import quaternion_error

#: ``|zeta|^2`` above this means the memory holds a previous sample (it is 0 or 1).
MEMORY_SET = 0.5


def path_lift(q, zeta_prev):
    """``(xi, have_prev)``: the sign of ``q`` closest to ``zeta_prev`` (xi = +-q).

    ``have_prev`` is 1 when ``zeta_prev`` holds a quaternion (``|zeta_prev|^2 > 1/2``), else
    0 and xi = q.  A tie (zeta_prev.q = 0) keeps q.

    Parameters
    ----------
    q : casadi.SX
        (4,) measured attitude quaternion, scalar first (either sign).
    zeta_prev : casadi.SX
        (4,) previous lifted, signed quaternion (memory ``zq0..zq3``; zeros = none).

    Returns
    -------
    xi : casadi.SX
        (4,) ``q`` or ``-q``, whichever is closer to ``zeta_prev``.
    have_prev : casadi.SX
        1 if ``zeta_prev`` holds a previous sample, else 0.
    """
    have = ca.dot(zeta_prev, zeta_prev) > MEMORY_SET
    flip = ca.logic_and(have, ca.dot(zeta_prev, q) < 0)
    return ca.if_else(flip, -q, q), have


def hysteresis_sign(e0, band, have_prev):
    """h in {-1, +1} of the hybrid law for the (lifted) error scalar part ``e0``.

    The lifted quaternion already carries the previous h, so the flow set is e0 >= -delta
    and the jump is h = -1 when e0 < -delta; with no previous sample the band is 0 and
    h = sign(e0), +1 at 0.

    Parameters
    ----------
    e0 : casadi.SX
        Scalar part of the quaternion error of eq. (29) for the lifted quaternion,
        dimensionless.
    band : float
        Hysteresis half-width delta, dimensionless, in (0, 1).
    have_prev : casadi.SX
        1 if the memory holds a previous sample, else 0 (then the band is 0).

    Returns
    -------
    casadi.SX
        h, -1 or +1.
    """
    return ca.if_else(e0 < -ca.if_else(have_prev, band, 0.0), -1.0, 1.0)


def attitude_error(law, q_track, q, zeta_prev, band):
    """``(e, zeta_next)``: the error fed to (32) and the next memory ``zq0..zq3``.

    ``law`` is ``"paper"`` or ``"hybrid"`` (see the module docstring); ``band`` is the
    hysteresis half-width delta (dimensionless, in (0, 1); a Python number: it is built
    into the expression).

    Parameters
    ----------
    law : {"paper", "hybrid"}
        The attitude law (``ControllerConfig.attitude_law``).
    q_track : casadi.SX
        (4,) quaternion the attitude loop tracks (q_d of eq. (27), or the command filter's).
    q : casadi.SX
        (4,) measured attitude quaternion, scalar first (either sign).
    zeta_prev : casadi.SX
        (4,) previous memory ``zq0..zq3`` (zeros = no previous sample).
    band : float
        Hysteresis half-width delta, dimensionless, in (0, 1) (used by ``"hybrid"`` only).

    Returns
    -------
    e : casadi.SX
        (4,) quaternion error of eq. (29) fed to eq. (32).
    zeta_next : casadi.SX
        (4,) next memory ``zq0..zq3`` (zeros under ``"paper"``).

    Raises
    ------
    quadsym.params.ParameterError
        For an unknown ``law`` or a ``band`` outside (0, 1).
    """
    if law == "paper":
        return quaternion_error(q_track, q), ca.DM.zeros(4)
    if law == "hybrid":
        if not 0.0 < float(band) < 1.0:
            raise ParameterError(f"hysteresis_band = {band!r} must be in (0, 1)")
        xi, have = path_lift(q, zeta_prev)
        e_lift = quaternion_error(q_track, xi)
        h = hysteresis_sign(e_lift[0], float(band), have)
        return h * e_lift, h * xi
    raise ParameterError(f"attitude_law = {law!r} must be one of {ATTITUDE_LAWS}")
