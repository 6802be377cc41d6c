"""``quadsym params list|write|show|check``: parameter files and presets from the command line.

``list`` prints the presets; ``write FILE [--preset NAME]`` writes a complete, commented
file; ``show [FILE | --preset NAME]`` prints the values and the derived quantities a
designer checks first (:mod:`quadsym.vehicle_check`); ``check`` also flies the scenario
with both controllers on the clipped rotors and exits 1 when the vehicle cannot fly the
gains (each reason on one line, naming the axis and the numbers), 0 otherwise.
"""
from __future__ import annotations

import sys

from .flags import command_parser

#: Exit code of ``params check`` when the vehicle cannot fly its gains.
EXIT_CANNOT_FLY = 1


def _source(args):
    """The parameters named by FILE or --preset (the paper's when neither), and their name."""
    import argparse
    from .params_flags import resolve
    from .presets import DEFAULT_PRESET
    if args.file is not None and args.preset is not None:
        from .validation import ParameterError
        raise ParameterError(f"give FILE ({args.file}) or --preset ({args.preset}), not both")
    params, _ = resolve(argparse.Namespace(params=args.file, preset=args.preset))
    name = (args.file if args.file is not None else
            f"preset {args.preset}" if args.preset is not None else f"preset {DEFAULT_PRESET} (the defaults)")
    return params, name


def _list(args):
    from . import presets
    width = max(len(n) for n in presets.names())
    for name in presets.names():
        print(f"{name:<{width}}  {presets.description(name)}")
    return 0


def _write(args):
    from . import presets
    from .outputs import atomic_file, check_file_destination
    check_file_destination(args.file)          # before any work: exit 2, one line
    name = args.preset or presets.DEFAULT_PRESET
    source = presets.path(name)                # the preset's text, with its sources
    presets.load(name)                         # (validated, as every preset is)
    with atomic_file(args.file) as tmp:
        tmp.write_text(source.read_text())
    print(f"wrote {args.file}: preset {name} (edit it, then `quadsym params check {args.file}`)")
    return 0


def _show(args, fly=False):
    from . import vehicle_check as vc
    params, source = _source(args)
    flights = vc.manoeuvre(params) if fly else None
    print(f"# {source}")
    for line in vc.report_lines(params, flights):
        print(line)
    failures, warnings = vc.findings(params, flights)
    for w in warnings:
        print(f"warning: {w}")
    if not fly:
        return 0
    for f in failures:
        print(f"cannot fly: {f}", file=sys.stderr)
    if failures:
        print(f"quadsym params check: {source} cannot fly its gains ({len(failures)} reasons)",
              file=sys.stderr)
        return EXIT_CANNOT_FLY
    print(f"quadsym params check: {source} flies its gains (both controllers converge, "
          f"the rotors hold them)")
    return 0


def register(sub):
    """Add ``quadsym params`` and its sub-commands to the ``quadsym`` parser.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``quadsym`` parser's sub-command group.
    """
    p = command_parser(sub, "params")
    ps = p.add_subparsers(dest="params_command", required=True, parser_class=type(p),
                          help="what to do with parameter files (required)")
    q = ps.add_parser("list", help="list the shipped presets")
    q.set_defaults(func=_list)
    q = ps.add_parser("write", help="write a complete, commented parameter file")
    q.add_argument("file", metavar="FILE", help="the file to write")
    q.add_argument("--preset", default=None, help="the preset to start from (default paper)")
    q.set_defaults(func=_write)
    for name, fly, text in (("show", False, "print the values and derived quantities"),
                            ("check", True, "also fly the scenario with both controllers; "
                                            "exit 1 if the vehicle cannot fly the gains")):
        q = ps.add_parser(name, help=text)
        q.add_argument("file", metavar="FILE", nargs="?", default=None,
                       help="a parameter file (default: the paper's values)")
        q.add_argument("--preset", default=None, help="a shipped preset instead of FILE")
        q.set_defaults(func=lambda args, fly=fly: _show(args, fly))


__all__ = ["register", "EXIT_CANNOT_FLY"]
