"""Presets: parameter files of real vehicles, shipped inside the package (quadsym/vehicles).

Each preset is a complete parameter file (:mod:`quadsym.params_file`) whose comments cite
the source of every value: ``paper`` (section 4, the default), ``crazyflie2`` (Bitcraze
Crazyflie 2.x) and ``x500`` (PX4's x500 Gazebo SITL model).  docs/vehicles.md lists them.
"""
from __future__ import annotations

from pathlib import Path

from .validation import ParameterError

#: The folder holding the preset files.
FOLDER = Path(__file__).resolve().parent / "vehicles"
#: The preset a run uses when none is named (the paper's vehicle and gains).
DEFAULT_PRESET = "paper"


def names():
    """The shipped presets' names, the default first.

    Returns
    -------
    list of str
        File stems of ``quadsym/vehicles/*.toml``.
    """
    found = sorted(p.stem for p in FOLDER.glob("*.toml"))
    return sorted(found, key=lambda n: n != DEFAULT_PRESET)


def path(name):
    """The file of preset ``name``.

    Parameters
    ----------
    name : str
        One of :func:`names`.

    Returns
    -------
    pathlib.Path
        Its TOML file.

    Raises
    ------
    ParameterError
        For an unknown name (the message lists the known ones).
    """
    known = names()
    if not (isinstance(name, str) and name in known):
        raise ParameterError(f"preset = {name!r} must be one of {', '.join(known)} "
                             "(`quadsym params list`)")
    return FOLDER / f"{name}.toml"


def load(name):
    """The :class:`quadsym.Params` of preset ``name``.

    Parameters
    ----------
    name : str
        One of :func:`names`.

    Returns
    -------
    Params
        The preset's vehicle, gains, configuration and scenario.
    """
    from .params_file import load as load_file
    return load_file(path(name))[0]


def description(name):
    """The one-line ``description`` of preset ``name``.

    Parameters
    ----------
    name : str
        One of :func:`names`.

    Returns
    -------
    str
        The file's ``description`` key.
    """
    from .params_file import tomllib
    return tomllib.loads(path(name).read_text()).get("description", "")


__all__ = ["FOLDER", "DEFAULT_PRESET", "names", "path", "load", "description"]
