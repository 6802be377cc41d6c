"""Parameter files: a :class:`quadsym.Params` read from and written to TOML.

One table per parameter dataclass, one key per field, units in comments::

    [vehicle]          # quadsym.Vehicle
    m = 0.468          # kg: mass
    [gains]            # quadsym.Gains
    [config]           # quadsym.ControllerConfig
    [scenario]         # quadsym.Scenario

A missing table or key takes the default of :mod:`quadsym.params`; an unknown table or
key, a value of the wrong type or a value a dataclass rejects raises
:class:`ParameterError` with one line naming the file, the table, the key, the value and
the rule.  The values are checked by the dataclasses themselves (one home for every
rule), so a file can hold nothing a Python caller could not pass.
"""
from __future__ import annotations

import dataclasses
import hashlib
import math
import sys
from pathlib import Path

from .params import ControllerConfig, Gains, Params, Scenario, Vehicle
from .validation import ParameterError

if sys.version_info >= (3, 11):
    import tomllib
else:                                   # pragma: no cover - Python 3.10
    import tomli as tomllib

#: The tables of a parameter file, in the order they are written: name -> dataclass.
TABLES = {"vehicle": Vehicle, "gains": Gains, "config": ControllerConfig, "scenario": Scenario}

#: Keys a file may hold besides the tables: a one-line description of the file.
TOP_LEVEL_KEYS = ("name", "description")


def _tuples(value):
    """TOML arrays (lists) as the tuples the dataclasses store, recursively."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def _where(source, table, key=None):
    return f"{source}: [{table}]" + (f" {key}" if key else "")


def params_from_mapping(data, source="<mapping>"):
    """A :class:`Params` from the tables of a parsed parameter file.

    Parameters
    ----------
    data : dict
        ``{"vehicle": {...}, "gains": {...}, "config": {...}, "scenario": {...}}`` (any
        table or key may be missing), as :func:`tomllib.loads` returns it; values in SI
        units, as the fields of :mod:`quadsym.params`.
    source : str
        What the messages call the data (the file's path).

    Returns
    -------
    Params
        The validated parameters.

    Raises
    ------
    ParameterError
        One line naming ``source``, the table, the key, the value and the rule, for an
        unknown table or key, a wrong type or a rejected value.
    """
    if not isinstance(data, dict):
        raise ParameterError(f"{source}: must be a table of tables, not {type(data).__name__}")
    for name, value in data.items():
        if name in TOP_LEVEL_KEYS:
            if not isinstance(value, str):
                raise ParameterError(f"{source}: {name} = {value!r} must be a string")
            continue
        if name not in TABLES:
            raise ParameterError(f"{source}: unknown table or key {name!r}; a parameter file "
                                 f"holds the tables {', '.join(TABLES)} (and {', '.join(TOP_LEVEL_KEYS)})")
        if not isinstance(value, dict):
            raise ParameterError(f"{source}: {name} = {value!r} must be a table [{name}]")
    parts = {}
    for table, cls in TABLES.items():
        values = data.get(table, {})
        fields = [f.name for f in dataclasses.fields(cls)]
        for key in values:
            if key not in fields:
                raise ParameterError(f"{_where(source, table, key)}: unknown key; "
                                     f"quadsym.{cls.__name__} has {', '.join(fields)}")
        try:
            parts[table] = cls(**{k: _tuples(v) for k, v in values.items()})
        except ParameterError as exc:
            key = _failed_key(str(exc), cls, values)
            raise ParameterError(f"{_where(source, table, key)}: {exc}") from None
    try:
        return Params(**parts)
    except ParameterError as exc:
        raise ParameterError(f"{source}: {exc}") from None


def _failed_key(message, cls, values):
    """The key a dataclass message names (``"Vehicle.m = ..."``), if the file set it."""
    prefix = f"{cls.__name__}."
    if message.startswith(prefix):
        key = message[len(prefix):].split(" ", 1)[0].split("[", 1)[0]
        return key if key in values else f"{key} (default)"
    return None


def load(path):
    """Read a parameter file.

    Parameters
    ----------
    path : str or os.PathLike
        A TOML file (:func:`write` makes a complete one).

    Returns
    -------
    params : Params
        The validated parameters.
    sha256 : str
        The hex SHA-256 of the file's bytes (what a run's manifest records).

    Raises
    ------
    ParameterError
        One line naming the file: missing or unreadable, a TOML syntax error (with its
        line), or a bad table, key or value (see :func:`params_from_mapping`).
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ParameterError(f"{p}: no such parameter file (make one with `quadsym params "
                             f"write {p}`)") from None
    except OSError as exc:
        raise ParameterError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ParameterError(f"{p}: is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{p}: is not valid TOML: {' '.join(str(exc).split())}") from None
    return params_from_mapping(data, str(p)), hashlib.sha256(raw).hexdigest()


def _toml_value(value):
    """A field value as TOML text (floats written so that they read back exactly)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise ParameterError(f"value {value!r} has no TOML form here (finite numbers only)")
        return repr(float(value))
    if isinstance(value, (tuple, list)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise ParameterError(f"value {value!r} of type {type(value).__name__} has no TOML form")


def to_text(params, name=None, description=None, sources=None):
    """The complete, commented parameter file of ``params`` (every key, its unit and meaning).

    Parameters
    ----------
    params : Params
        The values to write.
    name : str, optional
        A short name written as the file's ``name`` key (e.g. a preset's).
    description : str, optional
        One line written as ``description``.
    sources : dict, optional
        ``{"table.key": "where the value comes from"}``, written as a comment above the key.

    Returns
    -------
    str
        TOML text that :func:`load` reads back to ``params``.
    """
    if not isinstance(params, Params):
        raise ParameterError(f"params = {params!r} must be a quadsym.Params")
    sources = sources or {}
    lines = ["# quadsym parameter file: one table per parameter dataclass, SI units.",
             "# A missing key takes quadsym's default; `quadsym params show FILE` prints the",
             "# derived quantities, `quadsym params check FILE` flies the scenario."]
    if name is not None:
        lines.append(f"name = {_toml_value(name)}")
    if description is not None:
        lines.append(f"description = {_toml_value(description)}")
    for table, cls in TABLES.items():
        part = getattr(params, table)
        lines += ["", f"[{table}]  # quadsym.{cls.__name__}"]
        for f in dataclasses.fields(cls):
            unit, doc = f.metadata.get("unit", ""), f.metadata.get("doc", f.name)
            if f"{table}.{f.name}" in sources:
                lines.append(f"# source: {sources[f'{table}.{f.name}']}")
            value = getattr(part, f.name)
            note = f"  # {unit + ': ' if unit else ''}{doc}"
            if cls is Gains and f.name == "alpha_2" and not part.free_alpha_2:
                # derived from alpha_1 (Theorem 1): written as a comment so that a new
                # alpha_1 does not contradict it
                lines.append(f"# alpha_2 = {_toml_value(value)}{note}")
                continue
            lines.append(f"{f.name} = {_toml_value(value)}{note}")
    return "\n".join(lines) + "\n"


def write(params, path, **kwargs):
    """Write ``params`` as a complete, commented parameter file (atomically).

    Parameters
    ----------
    params : Params
        The values to write.
    path : str or os.PathLike
        The file to write; its directory must exist.
    **kwargs : dict
        ``name``, ``description``, ``sources`` as :func:`to_text`.

    Returns
    -------
    pathlib.Path
        The file written.
    """
    from .outputs import atomic_file
    text = to_text(params, **kwargs)
    with atomic_file(path) as tmp:
        Path(tmp).write_text(text)
    return Path(path)


def resolved(params):
    """The resolved values of ``params`` as plain JSON data (for a run's manifest).

    Parameters
    ----------
    params : Params
        The parameters a run used.

    Returns
    -------
    dict
        ``{table: {key: value}}`` with tuples as lists.
    """
    from .report import to_jsonable
    return to_jsonable(dataclasses.asdict(params))


__all__ = ["TABLES", "load", "write", "to_text", "params_from_mapping", "resolved"]
