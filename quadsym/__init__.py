"""quadsym: the quadrotor and finite-time controllers of Zhu, Du, Cheng & Chu, in CasADi.

The names below are loaded on first use (PEP 562), so that ``import quadsym.cli`` stays
cheap and the command has its interrupt handling in place before numpy and CasADi load.
"""
from .lazy import lazy_exports

#: Public name -> the module that defines it.
_EXPORTS = {"ControllerConfig": "params", "Gains": "params", "ParameterError": "params",
            "Params": "params", "Scenario": "params", "Vehicle": "params",
            "Controller": "controller", "SimulationError": "simulation",
            "LoopStructure": "structure", "QuadsymError": "errors", "UsageError": "errors",
            "Trajectory": "simulation", "simulate": "simulation"}
__all__ = sorted(_EXPORTS) + ["__version__"]



def _package_version():
    """One home: pyproject.toml's [project] version, via the install metadata."""
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("quadsym")
    except PackageNotFoundError:    # a source tree that was never installed
        return "0+unknown"


_exported = lazy_exports(__name__, _EXPORTS)


def __getattr__(name):
    if name == "__version__":
        globals()[name] = v = _package_version()
        return v
    return _exported(name)
