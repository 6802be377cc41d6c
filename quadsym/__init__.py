"""quadsym: the quadrotor and finite-time controllers of Zhu, Du, Cheng & Chu, in CasADi."""
from importlib.metadata import PackageNotFoundError, version as _version

from .params import (ControllerConfig, Gains, ParameterError, Params, Scenario,  # noqa: F401
                     Vehicle)
from .controller import Controller  # noqa: F401
from .simulation import SimulationError, Trajectory, simulate  # noqa: F401

try:                        # one home: pyproject.toml's [project] version, via the install
    __version__ = _version("quadsym")
except PackageNotFoundError:    # a source tree that was never installed
    __version__ = "0+unknown"
