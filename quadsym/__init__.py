"""quadsym: the quadrotor and finite-time controllers of Zhu, Du, Cheng & Chu, in CasADi."""
from .params import (ControllerConfig, Gains, ParameterError, Params, Scenario,  # noqa: F401
                     Vehicle)
from .controller import Controller  # noqa: F401
from .simulation import SimulationError, Trajectory, simulate  # noqa: F401

__version__ = "0.1.0"
