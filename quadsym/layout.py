"""Fixed orders of every vector that crosses a function boundary.

One place, one constant each: the simulator, the controller, the C export and the
analysis all index through these names, and ``tests/test_structure.py``
(``test_state_order_is_pinned``) pins them.

State (13): ``p`` position in the inertial NED frame (m), ``v`` its rate (m/s),
``q`` the attitude quaternion, scalar first, body -> inertial (eq. 4), and
``Omega`` the body angular velocity (rad/s) of eq. (7).
"""

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "q0", "q1", "q2", "q3", "wx", "wy", "wz")
NX = len(STATE_NAMES)
P = slice(0, 3)
V = slice(3, 6)
Q = slice(6, 10)
OMEGA = slice(10, 13)

REF_NAMES = ("xd", "yd", "zd")
NREF = len(REF_NAMES)

ROTOR_NAMES = ("w1", "w2", "w3", "w4")
NU = len(ROTOR_NAMES)

#: Controller memory: [initialised flag, a quaternion (4), an angular rate (3)] of the
#: Omega_d mode (see ``quadsym.omega_d``), then the hybrid attitude law's lifted, signed
#: measured quaternion zeta (``quadsym.attitude_law``; 0 = no previous sample, and always
#: 0 under the paper's law).  All zeros is the reset state.
MEM_NAMES = ("init", "mq0", "mq1", "mq2", "mq3", "mw1", "mw2", "mw3", "zq0", "zq1", "zq2", "zq3")
NMEM = len(MEM_NAMES)

#: Diagnostic outputs of one controller step, in order.
AUX_NAMES = (
    "mux", "muy", "muz",            # virtual inputs of eq. (16), m/s^2
    "T_d",                          # desired thrust of eq. (26), N
    "qd0", "qd1", "qd2", "qd3",     # desired quaternion of eqs. (26)-(27)
    "qt0", "qt1", "qt2", "qt3",     # quaternion the attitude loop tracks (q_d, or the
                                    # command filter's q_f; quadsym.omega_d)
    "Wd1", "Wd2", "Wd3",            # Omega_d, rad/s
    "dWd1", "dWd2", "dWd3",         # dOmega_d/dt, rad/s^2
    "e0", "e1", "e2", "e3",         # quaternion error of eq. (29)
    "tau1_cmd", "tau2_cmd", "tau3_cmd",  # torque of eq. (32), N m
    "T", "tau1", "tau2", "tau3",    # thrust/torques the clipped rotors produce
    "n_clipped",                    # rotors whose omega^2 was clipped this step
)
NAUX = len(AUX_NAMES)


def aux_index(name):
    """Index of ``name`` in :data:`AUX_NAMES` (raises ``KeyError`` naming it).

    Parameters
    ----------
    name : str
        One of :data:`AUX_NAMES`.

    Returns
    -------
    int
        Position of ``name`` in the controller's diagnostic output ``aux``.
    """
    try:
        return AUX_NAMES.index(name)
    except ValueError:
        raise KeyError(f"aux name {name!r} is not one of {AUX_NAMES}") from None
