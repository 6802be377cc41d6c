"""The options of a C export (:class:`ExportOptions`), checked on construction.

Their one home, and a light one: ``quadsym export-c --help`` and ``quadsym sil --help``
build their flags from it without importing numpy or CasADi; :mod:`quadsym_codegen.export`
generates the C from them.
"""
import re
from dataclasses import dataclass

from quadsym.errors import QuadsymError
from quadsym.params import ATTITUDE_LAWS, CONTROLLERS, DEFAULT_CONTROLLER, OMEGA_D_MODES, ControllerConfig
from quadsym.settings import breaking, setting

PRECISIONS = ("double", "float")
#: Orders of the exported rotor_speed[] outputs: output j is quadsym's rotor map[j] + 1.
#: "quadsym": rotors 1-4 as Vehicle.rotor_table() lists them; "px4": PX4's quad-X order
#: (1 front right CCW, 2 back left CCW, 3 front left CW, 4 back right CW); "crazyflie":
#: the Crazyflie's M1-M4 (front right CCW, back right CW, back left CCW, front left CW).
#: The flight-stack orders name X-frame positions, so they need ``Vehicle.frame == "x"``.
MOTOR_ORDERS = {"quadsym": (0, 1, 2, 3), "px4": (0, 2, 1, 3), "crazyflie": (0, 3, 2, 1)}
#: The frame each motor order belongs to (None: any).
MOTOR_ORDER_FRAME = {"quadsym": None, "px4": "x", "crazyflie": "x"}

_C_IDENT = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class ExportError(QuadsymError, ValueError):
    """An export option is not acceptable (the message names it)."""


@dataclass(frozen=True)
class ExportOptions:
    """The options of one export (checked on construction; they are fixed in the C).

    Parameters
    ----------
    controller : "ft" or "pd"
        Finite-time controller (16), (32) or the PD baseline of Remark 3.
    precision : "double" or "float"
        Arithmetic type ``<prefix>_real`` (:data:`PRECISIONS`).
    omega_d : str
        How the controller obtains Omega_d (one of :data:`quadsym.params.OMEGA_D_MODES`).
    prefix : str
        C identifier (``[A-Za-z][A-Za-z0-9_]*``, at most 40 characters) prefixed to every
        exported symbol and file name.
    attitude_law : str
        "paper" ((29) + (32) as printed) or "hybrid" (sign-invariant;
        :data:`quadsym.params.ATTITUDE_LAWS`).
    motor_order : str
        Order of the ``rotor_speed`` outputs, one of :data:`MOTOR_ORDERS` ("quadsym",
        "px4", "crazyflie"; the last two need an X-frame vehicle).

    Raises
    ------
    ExportError
        An option is not one of its accepted values.
    """

    controller: str = setting(DEFAULT_CONTROLLER, "the controller", choices=CONTROLLERS,
                              cli=False)         # the command's --controller
    precision: str = setting(PRECISIONS[0], "arithmetic type quadsym_real", choices=PRECISIONS)
    omega_d: str = setting(ControllerConfig.omega_d, "how the controller obtains Omega_d",
                           choices=OMEGA_D_MODES, cli=False)     # the typed --omega-d
    prefix: str = setting("quadsym", "C identifier prefixed to all symbols and files",
                          cli=False)             # a flag of its own: its type checks the identifier
    attitude_law: str = setting(ControllerConfig.attitude_law, "quaternion error fed to (32)",
                                choices=ATTITUDE_LAWS, cli=False)
    motor_order: str = setting(tuple(MOTOR_ORDERS)[0], "order of the rotor_speed outputs: "
                               "quadsym's rotors 1-4, PX4's quad-X order or the Crazyflie's "
                               "M1-M4 (the last two for an X-frame vehicle; the header lists "
                               "which output is which rotor)", choices=tuple(MOTOR_ORDERS))

    def __post_init__(self):
        bad = breaking(self)                  # the fields' choices (their one home)
        if bad is not None:
            name, value, what = bad
            raise ExportError(f"{name} = {value!r} must be {what}")
        if not (isinstance(self.prefix, str) and _C_IDENT.match(self.prefix)
                and len(self.prefix) <= 40):
            raise ExportError(f"prefix = {self.prefix!r} must be a C identifier "
                              "([A-Za-z][A-Za-z0-9_]*, at most 40 characters)")
