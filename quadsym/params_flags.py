"""The ``--params FILE`` / ``--preset NAME`` flags every flying, checking or exporting command has.

:func:`add_params_flags` adds them; :class:`TypedValue` is the argparse action that the
flags setting one value (``--rate``, ``--duration``, ...) use so that a value typed on the
command line is known to be typed; :func:`resolve` builds the run's
:class:`quadsym.Params` from the file or preset, then applies those typed flags over it
(:data:`OVERRIDES` says which flag sets which field), and returns a record of it all for
the output manifest (file, its SHA-256, preset, overrides, resolved values).
"""
from __future__ import annotations

import argparse
import dataclasses

#: Flag destination -> (table, field) of :class:`quadsym.Params` it overrides.
OVERRIDES = {"rate": ("config", "rate_hz"), "omega_d": ("config", "omega_d"),
             "attitude_law": ("config", "attitude_law"), "duration": ("scenario", "duration"),
             "disturbance": ("scenario", "disturbance")}

#: Gain flags' destinations (``--K-p``, ``--beta-2``, ...: None when not given), each the
#: :class:`quadsym.Gains` field of its name.
GAIN_FLAGS = ("K_p", "K_d", "alpha_1", "beta_1", "beta_2", "r")

#: Namespace attribute holding the destinations set on the command line.
TYPED = "_typed_flags"


class TypedValue(argparse.Action):
    """The ``action`` of a flag that overrides a parameter file's value: ``store``, and
    remember (in :data:`TYPED`) that the flag was typed."""

    def __call__(self, parser, namespace, values, option_string=None):
        setattr(namespace, self.dest, values)
        typed = set(getattr(namespace, TYPED, ()))
        typed.add(self.dest)
        setattr(namespace, TYPED, sorted(typed))      # a list: JSON-able in a manifest


def add_params_flags(p):
    """Add ``--params FILE`` and ``--preset NAME`` (mutually exclusive) to a command.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser.
    """
    from .presets import names
    g = p.add_mutually_exclusive_group()
    g.add_argument("--params", metavar="FILE", default=None,
                   help="parameter file (TOML: [vehicle], [gains], [config], [scenario]; "
                        "`quadsym params write FILE` makes one); flags typed here override it "
                        "(default: the paper's values, preset paper)")
    g.add_argument("--preset", metavar="NAME", default=None,
                   help=f"a shipped vehicle: {', '.join(names())} (`quadsym params list`; "
                        "default: none, the paper's values)")


def resolve(args):
    """The run's parameters: file or preset (or the paper's), then the typed flags over it.

    Parameters
    ----------
    args : argparse.Namespace
        Parsed arguments with ``params`` and ``preset`` (:func:`add_params_flags`), any of
        the :data:`OVERRIDES` destinations and any of the gain flags of
        :data:`GAIN_FLAGS` (None when not given).

    Returns
    -------
    params : Params
        The validated parameters of the run.
    record : dict
        ``file``, ``sha256``, ``preset``, ``overrides`` ({table.field: value}) and
        ``resolved`` (every value), for the output manifest.

    Raises
    ------
    ParameterError
        For a bad file, an unknown preset or an override the parameters reject (the
        message names the flag).
    """
    from . import presets
    from .params import Params
    from .params_file import load, resolved
    from .validation import ParameterError
    file, preset, sha = getattr(args, "params", None), getattr(args, "preset", None), None
    if file is not None:
        params, sha = load(file)
    elif preset is not None:
        params, sha = load(presets.path(preset))
    else:
        params = Params()
    overrides = {}
    for dest in sorted(getattr(args, TYPED, ())):
        if dest not in OVERRIDES:
            continue
        table, field = OVERRIDES[dest]
        value = getattr(args, dest)
        overrides[f"{table}.{field}"] = value
        part = getattr(params, table)
        try:
            params = dataclasses.replace(params, **{table: dataclasses.replace(part, **{field: value})})
        except ParameterError as exc:
            raise ParameterError(f"--{dest.replace('_', '-')} {value!r} with "
                                 f"{file or preset or 'the defaults'}: {exc}") from None
    gains = {name: tuple(v) if isinstance(v, list) else v for name in GAIN_FLAGS
             if (v := getattr(args, name, None)) is not None}
    if gains:
        overrides.update({f"gains.{name}": getattr(args, name) for name in gains})
        if "alpha_1" in gains and not params.gains.free_alpha_2:
            gains["alpha_2"] = None         # Theorem 1's alpha_2 of the new alpha_1
        try:
            params = dataclasses.replace(params, gains=dataclasses.replace(params.gains, **gains))
        except ParameterError as exc:
            bad = next((n for n in gains if f".{n} " in str(exc)), None)
            raise ParameterError(f"--{bad.replace('_', '-')}: {exc}" if bad else str(exc)) from None
    record = dict(file=None if file is None else str(file), preset=preset, sha256=sha,
                  overrides=overrides, resolved=resolved(params))
    return params, record


def announce(record):
    """Print :func:`override_line` when a typed flag overrode a file or preset.

    Parameters
    ----------
    record : dict
        :func:`resolve`'s record.
    """
    line = override_line(record)
    if line:
        print(line)


def override_line(record):
    """One line saying which typed flags overrode the file (empty if none or no file).

    Parameters
    ----------
    record : dict
        :func:`resolve`'s record.

    Returns
    -------
    str
        E.g. ``"config.rate_hz = 500.0 from the command line overrides vehicle.toml"``.
    """
    source = record["file"] or (record["preset"] and f"preset {record['preset']}")
    if not (source and record["overrides"]):
        return ""
    return (", ".join(f"{k} = {v!r}" for k, v in record["overrides"].items())
            + f" from the command line override {source}")


__all__ = ["OVERRIDES", "GAIN_FLAGS", "TypedValue", "add_params_flags", "resolve", "announce",
           "override_line"]
