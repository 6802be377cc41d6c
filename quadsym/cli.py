"""The ``quadsym`` command.

``quadsym`` owns ``simulate`` and ``reproduce``; ``campaign`` (:mod:`quadsym.campaign.command`)
and the other packages add subcommands through
the entry-point group ``quadsym.commands`` (declared in pyproject.toml): each entry point
is a function ``register(subparsers)`` that adds its parser and sets ``func`` to a
handler ``handler(args) -> int``.  So ``quadsym.cli`` never imports ``codegen``,
``analysis`` or the campaign.  A wrong flag or value prints one line and exits with code 2;
an unknown flag, command or choice names the nearest one (difflib).  Flags that set a
parameter take their default, unit and meaning from the dataclass field
(:func:`param_help`), so the help and the API cannot disagree.
"""
import os
import signal
import sys

from .interrupts import SIGNAL_WORDS  # light: os, signal, sys, threading, time


def _interrupted_while_starting(signum, frame):
    """Ctrl-C, SIGTERM or SIGHUP before :func:`main` has its own handling in place: one
    line, exit 128 + the signal's number."""
    word = SIGNAL_WORDS.get(signal.Signals(signum), "interrupted")
    os.write(2, f"quadsym: {word} while starting; nothing was written\n".encode())
    os._exit(128 + int(signum))


if __name__ == "__main__" or os.path.basename(sys.argv[0]) == "quadsym":   # the command itself
    for _sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if signal.getsignal(_sig) is not signal.SIG_IGN:       # nohup's SIGHUP stays ignored
            signal.signal(_sig, _interrupted_while_starting)

import argparse  # noqa: E402  (after the handler: the rest of the start-up is interruptible)
import difflib  # noqa: E402
import re  # noqa: E402
from pathlib import Path  # noqa: E402

from .errors import QuadsymError, exception_chain  # noqa: E402
from .params_flags import TypedValue, add_params_flags, announce, resolve  # noqa: E402


def _p():
    """quadsym.params, imported when first needed: importing this module stays cheap, so
    :func:`main` has its interrupt handling in place before numpy and CasADi load."""
    from . import params
    return params


class UsageError(QuadsymError):
    """A command-line value that is well-formed but not acceptable (exit code 2)."""


def _format_default(value):
    if isinstance(value, tuple):
        return " ".join(_format_default(v) for v in value)
    if isinstance(value, float):
        shown = f"{value:g}"
        if float(shown) != value:               # -0.285714 is not -2/7: show the fraction
            frac = _simple_fraction(value)
            return frac if frac is not None else shown
        return shown
    return str(value)


def _simple_fraction(value):
    """``-2/7`` for -0.2857142857142857 (a fraction with a denominator up to 12 that is the
    float exactly), else None: exponents are fractions in the paper."""
    from fractions import Fraction
    f = Fraction(value).limit_denominator(12)
    return str(f) if float(f) == value else None


def real_or_fraction(text):
    """An argparse type: a finite real number, or a fraction ``p/q`` (``-2/7``).

    Parameters
    ----------
    text : str
        The flag's value.

    Returns
    -------
    float
        The number.

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is neither a finite number nor a fraction of two integers.
    """
    from fractions import Fraction
    import math
    try:
        value = float(Fraction(text.strip())) if "/" in text else float(text)
    except (ValueError, ZeroDivisionError):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number or a fraction p/q "
                                         "(e.g. -2/7)") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number")
    return value


def param_default(cls, name):
    """The default of field ``name`` of a parameter dataclass (its one home, quadsym.params).

    Parameters
    ----------
    cls : type
        A parameter dataclass of :mod:`quadsym.params` (e.g. ``ControllerConfig``).
    name : str
        Name of one of its fields.

    Returns
    -------
    object
        The field's default value (in the field's unit).
    """
    return _p().describe(cls, name)[0]


def param_help(cls, name, text=None):
    """Help for a flag that sets ``cls.name``: its meaning, unit and default, from the dataclass.

    ``"controller sample rate (zero-order hold), Hz (default 1000)"``; ``text`` replaces
    the field's own description.

    Parameters
    ----------
    cls : type
        A parameter dataclass of :mod:`quadsym.params`.
    name : str
        Name of one of its fields.
    text : str, optional
        Description replacing the field's own.

    Returns
    -------
    str
        The help text (``%`` escaped for argparse).
    """
    default, unit, doc = _p().describe(cls, name)
    unit = "dimensionless" if unit == "1" else unit
    shown = "Theorem 1's rule" if default is None else _format_default(default)
    return f"{text or doc}{', ' + unit if unit else ''} (default {shown})".replace("%", "%%")


def _close(word, candidates):
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.6)
    return match[0] if match else None


class _Parser(argparse.ArgumentParser):
    """One-line errors (exit code 2) that suggest the nearest flag, command or choice."""

    def parse_known_args(self, args=None, namespace=None):
        self._argv = list(sys.argv[1:] if args is None else args)
        return super().parse_known_args(args, namespace)

    def _subcommand_parser(self):
        """The subcommand's parser named in the command line, or this parser."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                for token in getattr(self, "_argv", ()):
                    if token in action.choices:
                        return action.choices[token]
        return self

    def _suggestion(self, message):
        m = re.match(r"unrecognized arguments: (.*)", message)
        if m:
            options = [o for a in self._subcommand_parser()._actions for o in a.option_strings]
            hints = [(tok.split("=")[0], hint) for tok in m.group(1).split()
                     if tok.startswith("-") and (hint := _close(tok.split("=")[0], options))]
            if len(hints) == 1:
                return f" (did you mean {hints[0][1]}?)"
            return (" (did you mean " + ", ".join(f"{h} for {t}" for t, h in hints) + "?)"
                    if hints else "")
        m = re.search(r"invalid choice: '?(.*?)'? \(choose from (.*)\)$", message)
        if m:
            hint = _close(m.group(1), [c.strip().strip("'") for c in m.group(2).split(",")])
            return f" (did you mean {hint!r}?)" if hint else ""
        return ""

    def error(self, message):
        message = " ".join(message.split())
        self.exit(2, f"{self.prog}: error: {message}{self._suggestion(message)}\n")


def nonnegative_float(text):
    """An argparse type: a finite float >= 0 (the message names the value and the rule).

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    float
        The value.

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is not a number, or not finite and >= 0.
    """
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (0 <= val < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number >= 0")
    return val


def positive_float(text):
    """An argparse type: a finite float > 0 (the message names the value and the rule).

    Parameters
    ----------
    text : str
        The command-line value.

    Returns
    -------
    float
        The value.

    Raises
    ------
    argparse.ArgumentTypeError
        If ``text`` is not a number, or not finite and > 0.
    """
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (val > 0 and val != float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return val


def integer_at_least(minimum):
    """An argparse type: an integer >= ``minimum`` (the message names the value and the rule).

    Parameters
    ----------
    minimum : int
        Smallest accepted value.

    Returns
    -------
    callable
        ``parse(text) -> int``, raising ``argparse.ArgumentTypeError`` for a bad value.
    """
    def parse(text):
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{text!r} must be an integer >= {minimum}")
        return v
    return parse


def add_controller_flag(p, text="finite-time (16)+(32) or the PD baseline of Remark 3"):
    """Add ``--controller`` (``ft`` or ``pd``, default the finite-time controller).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser the flag is added to.
    text : str
        Help text of the flag (the default is appended).
    """
    P = _p()
    p.add_argument("--controller", choices=P.CONTROLLERS, default=P.DEFAULT_CONTROLLER,
                   help=f"{text} (default {P.DEFAULT_CONTROLLER})")


def add_omega_d_flag(p):
    """Add ``--omega-d``: how Omega_d and dOmega_d/dt are obtained (``ControllerConfig.omega_d``).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser the flag is added to.
    """
    P = _p()
    p.add_argument("--omega-d", choices=P.OMEGA_D_MODES, action=TypedValue,
                   default=param_default(P.ControllerConfig, "omega_d"),
                   help=param_help(P.ControllerConfig, "omega_d"))


def add_rate_flag(p):
    """Add ``--rate``: the controller sample rate in Hz (``ControllerConfig.rate_hz``).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser the flag is added to.
    """
    C = _p().ControllerConfig
    p.add_argument("--rate", type=positive_float, default=param_default(C, "rate_hz"), action=TypedValue,
                   help=param_help(C, "rate_hz"))


def add_duration_flag(p, text=None):
    """Add ``--duration``: the simulated time in s (``Scenario.duration``).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser the flag is added to.
    text : str, optional
        Help text replacing the field's own description.
    """
    S = _p().Scenario
    p.add_argument("--duration", type=positive_float, default=param_default(S, "duration"),
                   action=TypedValue,
                   help=param_help(S, "duration", text))


def add_disturbance_flag(p):
    """Add ``--disturbance``: section 4.2's d(t) (``Scenario.disturbance``).

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser the flag is added to.
    """
    P = _p()
    p.add_argument("--disturbance", choices=P.DISTURBANCE_MODES, action=TypedValue,
                   default=param_default(P.Scenario, "disturbance"),
                   help=param_help(P.Scenario, "disturbance"))


def add_common_flags(p):
    """Flags shared by commands that fly the paper's controllers.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser the flag is added to.
    """
    add_controller_flag(p)
    add_omega_d_flag(p)
    add_rate_flag(p)


def _simulate(args):
    from .outputs import atomic_file, check_file_destination
    from .simulation import simulate
    check_file_destination(args.out)          # before any work: exit 2, one line
    params, record = resolve(args)
    announce(record)
    tr = simulate(controller=args.controller, integrator=args.integrator, params=params)
    with atomic_file(args.out) as tmp:        # the CSV appears whole or not at all
        tr.to_csv(tmp)
    e = tr.p[-1] - tr.ref[-1]
    print(f"wrote {args.out}: {tr.t.size} samples, final position error "
          f"({e[0]:+.2e}, {e[1]:+.2e}, {e[2]:+.2e}) m, clipped rotor-samples "
          f"{int(tr.n_clipped.sum())}")
    return 0


def _reproduce(args):
    from .reproduce import reproduce
    params, record = resolve(args)
    announce(record)
    reproduce(args.out_dir, band=args.band, animation=args.animation, readings=args.readings,
              params=params, params_record=record)
    return 0


def command_parser(sub, name):
    """Add subcommand ``name`` with its line in ``quadsym --help`` and its description, both
    from :mod:`quadsym.command_docs` (what it does, writes and costs, an example).

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The ``quadsym`` subparsers.
    name : str
        The command (a key of :data:`quadsym.command_docs.COMMANDS` and ``SUMMARIES``).

    Returns
    -------
    argparse.ArgumentParser
        The command's parser.
    """
    from .command_docs import SUMMARIES, description
    return sub.add_parser(name, help=SUMMARIES[name], description=description(name),
                          formatter_class=argparse.RawDescriptionHelpFormatter)


def build_parser(load=None):
    """The ``quadsym`` parser: ``simulate``, ``reproduce`` and the entry-point subcommands.

    Parameters
    ----------
    load : collection of str, optional
        The entry-point commands whose flags are built (their modules imported); each other
        one gets a placeholder with its help line only.  None (default): all of them.
        :func:`main` loads only the command it runs, so ``quadsym --help``, ``--version`` and
        ``simulate``/``reproduce`` import no plugin.

    Returns
    -------
    argparse.ArgumentParser
        The parser (one-line errors with the nearest flag, command or choice).
    """
    from importlib.metadata import entry_points

    from . import __version__
    from .structure import INTEGRATORS
    from .params import ATTITUDE_LAWS, ControllerConfig
    from .command_docs import OVERVIEW, START
    parser = _Parser(prog="quadsym", description=OVERVIEW, epilog=START,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                        help="print the package version and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = command_parser(sub, "simulate")
    add_common_flags(p)
    add_disturbance_flag(p)
    add_duration_flag(p)
    p.add_argument("--integrator", choices=INTEGRATORS, default=INTEGRATORS[0],
                   help="plant integrator over each controller period (default %(default)s)")
    p.add_argument("--attitude-law", choices=ATTITUDE_LAWS, action=TypedValue,
                   default=param_default(ControllerConfig, "attitude_law"),
                   help=param_help(ControllerConfig, "attitude_law"))
    p.add_argument("--out", required=True, help="CSV file to write (required)")
    add_params_flags(p)
    p.set_defaults(func=_simulate)

    p = command_parser(sub, "reproduce")
    p.add_argument("--out-dir", required=True, help="directory for tables, figures and JSON "
                                                     "(required)")
    p.add_argument("--band", type=positive_float, default=0.02,
                   help="relative band of the secondary settling table, a fraction of each "
                        "step (default %(default)s; the headline Table 1 uses 1 mm, "
                        "quadsym.band_study.HEADLINE)")
    add_duration_flag(p, "simulated time of each run")
    add_rate_flag(p)
    p.add_argument("--animation", action="store_true",
                   help="also write flight.gif, FT and PD side by side in 3D (about 75 s on 2 cores; "
                        "default off)")
    p.add_argument("--readings", action="store_true",
                   help="also fly the readings the paper points to: ideal actuators, the "
                        "backward-difference start-up, every mode as an ensemble of one-ulp "
                        "perturbations (about 2 minutes; default off)")
    add_params_flags(p)
    p.set_defaults(func=_reproduce)

    for ep in sorted(entry_points(group="quadsym.commands"), key=lambda e: e.name):
        if load is None or ep.name in load:
            ep.load()(sub)
        else:
            command_parser(sub, ep.name)      # listed in --help; its flags load when it runs
    return parser



#: The arguments :func:`main` parsed (without the program name), for a command that tells
#: the user how to run it again (the campaign's ``--resume`` line).
INVOCATION = []


def invocation(*extra):
    """The command line :func:`main` ran, as a shell line, with ``extra`` words appended
    (those already in it are not repeated).

    Parameters
    ----------
    *extra : str
        Words to append, e.g. ``"--resume"``.

    Returns
    -------
    str
        ``"quadsym ..."``, quoted for a POSIX shell.
    """
    import shlex
    words = list(INVOCATION) + [w for w in extra if w not in INVOCATION]
    return shlex.join(["quadsym", *words])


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
    from .interrupts import what_happened
    journal = sys.modules.get("quadsym.campaign.journal")     # loaded only by a campaign
    more = journal.kept_line() if journal is not None else ""
    return f"quadsym {args.command}: {what_happened()}; {kept}{more}"


#: Values argparse would take for an option (they start with "-" but are not a number it
#: knows): glued to their flag, so the flag's own type names the value and its rule.
_NEGATIVE_WORDS = {"-inf", "-infinity", "-nan"}
#: Negative numbers argparse does not know as numbers: exponent forms and fractions
#: ("-1e-3", "-2/7").
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)(e[+-]?\d+)?(/\d+)?$", re.I)
#: The negative numbers argparse itself takes as values (argparse._negative_number_matcher).
_ARGPARSE_NEGATIVE = re.compile(r"^-\d+$|^-\d*\.\d+$")


def _glue_negative_words(argv):
    """``["--rate", "-inf"]`` -> ``["--rate=-inf"]``: argparse reads "-inf" as an unknown
    option ("expected one argument"); glued, the flag's type says "-inf" is not allowed."""
    out = []
    for tok in argv:
        tok = str(tok)
        if ((tok.lower() in _NEGATIVE_WORDS
             or (_NEGATIVE_NUMBER.match(tok) and not _ARGPARSE_NEGATIVE.match(tok))) and out
                and out[-1].startswith("--") and "=" not in out[-1]):
            out[-1] = f"{out[-1]}={tok}"
        else:
            out.append(tok)
    return out


def main(argv=None):
    """Run the command; exit codes: 0 ok, 1 run failed, 2 usage, 130 interrupted (Ctrl-C),
    143 terminated (SIGTERM), 129 hung up (SIGHUP).

    An interrupt (SIGINT, SIGTERM or SIGHUP to the process or its group) ends every
    command the same way:
    the output set being built is removed (quadsym.outputs), one line says what was kept,
    no traceback.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments without the program name; default ``sys.argv[1:]``.

    Returns
    -------
    int
        The exit code.
    """
    args = watchdog = None

    def line():
        return (_interrupted_line(args) if args is not None and hasattr(args, "command")
                else "quadsym: interrupted")

    try:
        from .interrupts import Watchdog
        watchdog = Watchdog(line).start()   # exits even if the main thread is inside C code
        if any(signal.getsignal(sig) is _interrupted_while_starting
               for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)):
            from .interrupts import install_handlers
            install_handlers()      # now SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt
        from .errors import SimulationError
        from .params import ParameterError      # numpy and CasADi load with a command, interruptibly
        words = _glue_negative_words(sys.argv[1:] if argv is None else argv)
        command = next((w for w in words if not w.startswith("-")), None)   # the one to load
        parser = build_parser(load={command} - {None})
        if not words:                   # bare `quadsym`: what there is, not one error line
            parser.print_help(sys.stderr)
            return 2
        import quadsym.cli as this      # the imported module too, when run as __main__ (-m)
        INVOCATION[:] = this.INVOCATION[:] = words
        args = parser.parse_args(words)
        try:
            return args.func(args)
        except (ParameterError, UsageError, ValueError, FileExistsError, FileNotFoundError,
                NotADirectoryError, IsADirectoryError, PermissionError, SimulationError) as exc:
            if watchdog.interrupt_seen(0.05):       # the interrupt, in another error's guise
                raise KeyboardInterrupt from exc
            if isinstance(exc, SimulationError):    # a run that failed, not a usage error
                print(f"quadsym {args.command}: simulation failed: {exc}", file=sys.stderr)
                return 1
            print(f"quadsym {args.command}: error: {exc}", file=sys.stderr)
            return 2
        except (OSError, RuntimeError) as exc:
            from .outputs import DiskFullError, is_disk_full
            if not (isinstance(exc, DiskFullError) or is_disk_full(exc)):
                raise
            if watchdog.interrupt_seen(0.05):
                raise KeyboardInterrupt from exc
            where = exc if isinstance(exc, DiskFullError) else (
                f"no space left on device ({getattr(exc, 'filename', None) or 'while writing'})")
            print(f"quadsym {args.command}: error: {where}", file=sys.stderr)
            return 1
    except KeyboardInterrupt:
        if watchdog is None:
            from .interrupts import exit_code, what_happened
            print(f"quadsym: {what_happened()} while starting; nothing was written", file=sys.stderr)
            return exit_code()
        return _interrupted(watchdog, line)
    except Exception as exc:
        # A KeyboardInterrupt raised inside a C extension comes back as a SystemError, or,
        # from SWIG's argument conversion (CasADi), as another error with no trace of it:
        # if a SIGINT has arrived, it is the interrupt.
        if watchdog is None or not (_caused_by_interrupt(exc) or watchdog.interrupt_seen()):
            raise
        return _interrupted(watchdog, line)
    finally:
        if watchdog is not None:
            watchdog.finish()


def _caused_by_interrupt(exc):
    return any(isinstance(e, KeyboardInterrupt) for e in exception_chain(exc))


def _interrupted(watchdog, line):
    """After Ctrl-C (or SIGTERM, SIGHUP): remove what was being built, end children, print
    one line, exit 128 + the signal's number."""
    import os
    import signal
    from .interrupts import ENDING_SIGNALS, end_children, exit_code
    from .outputs import abort_open
    for sig in ENDING_SIGNALS:                       # a second signal cannot break the exit
        signal.signal(sig, signal.SIG_IGN)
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
        os._exit(exit_code())
    return exit_code()


if __name__ == "__main__":
    sys.exit(main())
