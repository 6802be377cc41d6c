"""The ``quadsym`` command.

``quadsym`` owns ``simulate`` and ``reproduce``; other packages add subcommands through
the entry-point group ``quadsym.commands`` (declared in pyproject.toml): each entry point
is a function ``register(subparsers)`` that adds its parser and sets ``func`` to a
handler ``handler(args) -> int``.  So ``quadsym`` never imports ``codegen`` or
``analysis``.  A wrong flag or value prints one line and exits with code 2.
"""
import argparse
import sys
from importlib.metadata import entry_points
from pathlib import Path

from .params import DISTURBANCE_MODES, OMEGA_D_MODES, ParameterError
from .simulation import SimulationError


class UsageError(Exception):
    """A command-line value that is well-formed but not acceptable (exit code 2)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def positive_float(text):
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (val > 0 and val != float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return val


def integer_at_least(minimum):
    """An argparse type: an integer >= ``minimum`` (the message names the value and the rule)."""
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} must be an integer >= {minimum}")
        return v
    return parse


def add_common_flags(p):
    """Flags shared by commands that fly the paper's controllers."""
    p.add_argument("--controller", choices=("ft", "pd"), default="ft",
                   help="finite-time (16)+(32) or the PD baseline of Remark 3")
    p.add_argument("--omega-d", choices=OMEGA_D_MODES, default=None,
                   help="how Omega_d and its derivative are obtained (default: filter)")
    p.add_argument("--rate", type=positive_float, default=1000.0, help="controller rate, Hz")


def _simulate(args):
    from .outputs import atomic_file, check_file_destination
    from .simulation import simulate
    check_file_destination(args.out)          # before any work: exit 2, one line
    tr = simulate(controller=args.controller, disturbance=args.disturbance,
                  duration=args.duration, rate_hz=args.rate, omega_d=args.omega_d,
                  integrator=args.integrator)
    with atomic_file(args.out) as tmp:        # the CSV appears whole or not at all
        tr.to_csv(tmp)
    e = tr.p[-1] - tr.ref[-1]
    print(f"wrote {args.out}: {tr.t.size} samples, final position error "
          f"({e[0]:+.2e}, {e[1]:+.2e}, {e[2]:+.2e}) m, clipped rotor-samples "
          f"{int(tr.n_clipped.sum())}")
    return 0


def _reproduce(args):
    from .reproduce import reproduce
    reproduce(args.out_dir, band=args.band, duration=args.duration, rate_hz=args.rate)
    return 0


def build_parser():
    parser = _Parser(prog="quadsym", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("simulate", help="fly the section 4 scenario and write a CSV")
    add_common_flags(p)
    p.add_argument("--disturbance", choices=DISTURBANCE_MODES, default="none")
    p.add_argument("--duration", type=positive_float, default=40.0, help="seconds")
    p.add_argument("--integrator", choices=("rk4", "cvodes"), default="rk4")
    p.add_argument("--out", required=True, help="CSV file to write")
    p.set_defaults(func=_simulate)

    p = sub.add_parser("reproduce", help="reproduce section 4: Table 1, Figs 3-5")
    p.add_argument("--out-dir", required=True)
    p.add_argument("--band", type=positive_float, default=0.02,
                   help="convergence band as a fraction of the step size (default 0.02)")
    p.add_argument("--duration", type=positive_float, default=40.0)
    p.add_argument("--rate", type=positive_float, default=1000.0, help="controller rate, Hz")
    p.set_defaults(func=_reproduce)

    from .campaign import register as register_campaign
    register_campaign(sub)

    for ep in sorted(entry_points(group="quadsym.commands"), key=lambda e: e.name):
        ep.load()(sub)
    return parser


def _interrupted_line(args):
    """The one line printed after Ctrl-C: what was interrupted and what was kept."""
    from .outputs import HISTORY
    done = [d for d, state in HISTORY if state == "committed"]
    target = getattr(args, "out_dir", None) or getattr(args, "out", None)
    if done:
        kept = f"completed before the interrupt: {', '.join(done)}"
    elif target is not None and Path(target).exists():
        kept = f"the previous contents of {target} are untouched, nothing of this run was kept"
    elif target is not None:
        kept = f"nothing was written ({target} does not exist)"
    else:
        kept = "nothing was written"
    return f"quadsym {args.command}: interrupted; {kept}"


def main(argv=None):
    """Run the command; exit codes: 0 ok, 1 run failed, 2 usage, 130 interrupted (Ctrl-C).

    An interrupt (SIGINT to the process or its group) ends every command the same way:
    the output set being built is removed (quadsym.outputs), one line says what was kept,
    no traceback.
    """
    from .interrupts import Watchdog
    args = None

    def line():
        return (_interrupted_line(args) if args is not None and hasattr(args, "command")
                else "quadsym: interrupted")

    watchdog = Watchdog(line).start()   # exits even if the main thread is inside C code
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        try:
            return args.func(args)
        except (ParameterError, UsageError, ValueError, FileExistsError, FileNotFoundError,
                NotADirectoryError, IsADirectoryError, PermissionError) as exc:
            print(f"quadsym {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except SimulationError as exc:      # a run that failed, not a usage error
            print(f"quadsym {args.command}: simulation failed: {exc}", file=sys.stderr)
            return 1
    except KeyboardInterrupt:
        return _interrupted(watchdog, line)
    except SystemError as exc:          # a KeyboardInterrupt raised inside a C extension
        if not _caused_by_interrupt(exc):
            raise
        return _interrupted(watchdog, line)
    finally:
        watchdog.finish()


def _caused_by_interrupt(exc):
    while exc is not None:
        if isinstance(exc, KeyboardInterrupt):
            return True
        exc = exc.__cause__ or exc.__context__
    return False


def _interrupted(watchdog, line):
    """After Ctrl-C: remove what was being built, end children, print one line, exit 130."""
    import os
    import signal
    from .interrupts import EXIT_INTERRUPTED, end_children
    from .outputs import abort_open
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # a second Ctrl-C cannot break the exit
    watchdog.finish()
    abort_open()
    end_children()
    print(line(), file=sys.stderr, flush=True)
    main_module = sys.modules.get("__main__")
    if (getattr(main_module, "main", None) is main
            or getattr(getattr(main_module, "__spec__", None), "name", None) == __name__):
        # The process is this command: exit now with 130.  (An interrupt that a C extension
        # saw first can leave CPython's "unhandled KeyboardInterrupt" flag set, which would
        # turn a normal exit into a death by SIGINT, status -2.)
        sys.stdout.flush()
        os._exit(EXIT_INTERRUPTED)
    return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
