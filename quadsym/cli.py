"""The ``quadsym`` command: the host that parses a command line and runs one command.

Every command is a plugin registered through the entry-point group ``quadsym.commands``
(declared in pyproject.toml): each entry point is a function ``register(subparsers)`` that
adds its parser (built with the flag library :mod:`quadsym.flags`) and sets ``func`` to a
handler ``handler(args) -> int``.  ``simulate`` and ``reproduce`` are
:mod:`quadsym.flight_commands`; ``campaign`` is :mod:`quadsym.campaign.command`; the others
live in ``quadsym_codegen`` and ``quadsym_analysis``, which this module never imports.
:func:`main` builds only the command it runs (the others get their help line), so
``quadsym --help``, ``--version`` and ``CMD --help`` import neither numpy nor CasADi.

A wrong flag or value prints one line and exits with code 2; an unknown flag, command or
choice names the nearest one (difflib).  An error quadsym raises on purpose
(:class:`quadsym.QuadsymError`) is one line; any other exception is a bug and keeps its
traceback (exit code 1).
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

from .errors import QuadsymError, UsageError, exception_chain  # noqa: E402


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
            options = [o for a in self._subcommand_parser()._actions for o in a.option_strings
                       if a.help is not argparse.SUPPRESS]     # not an old spelling kept one release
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


def build_parser(load=None):
    """The ``quadsym`` parser: every command of the entry-point group ``quadsym.commands``.

    Parameters
    ----------
    load : collection of str, optional
        The entry-point commands whose flags are built (their modules imported); each other
        one gets a placeholder with its help line only.  None (default): all of them.
        :func:`main` loads only the command it runs, so ``quadsym --help``, ``--version`` and
        ``CMD --help`` import only that command's plugin.

    Returns
    -------
    argparse.ArgumentParser
        The parser (one-line errors with the nearest flag, command or choice).
    """
    from importlib.metadata import entry_points

    from . import __version__
    from .command_docs import OVERVIEW, START, SUMMARIES
    from .flags import command_parser
    parser = _Parser(prog="quadsym", description=OVERVIEW, epilog=START,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}",
                        help="print the package version and exit")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    order = list(SUMMARIES)                   # quadsym --help lists them in this order
    eps = {ep.name: ep for ep in entry_points(group="quadsym.commands")}
    for name in sorted(eps, key=lambda n: (order.index(n) if n in order else len(order), n)):
        if load is None or name in load:
            eps[name].load()(sub)
        else:
            command_parser(sub, name)         # listed in --help; its flags load when it runs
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
        except (QuadsymError, OSError, RuntimeError) as exc:
            reported = _one_line_error(args, exc)
            if reported is None:                    # not an error quadsym reports: a bug
                raise
            if watchdog.interrupt_seen(0.05):       # the interrupt, in another error's guise
                raise KeyboardInterrupt from exc
            code, message = reported
            print(message, file=sys.stderr)
            return code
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


#: Errors of the file system that a user's path causes (exit code 2, one line).
_PATH_ERRORS = (FileExistsError, FileNotFoundError, NotADirectoryError, IsADirectoryError,
                PermissionError)


def _one_line_error(args, exc):
    """``(exit code, one line)`` for ``exc``, or None for an error that is not one quadsym
    reports (a bug: its traceback stays).

    A bad value or command line (a ``QuadsymError`` that is a ``ValueError``, or
    :class:`quadsym.UsageError`) and a path the user gave that cannot be used exit with 2; a
    flight that failed and a full disk with 1.  A plain ``ValueError``, or any other error,
    is not a usage error: it propagates.
    """
    from .errors import SimulationError
    from .outputs import DiskFullError, is_disk_full
    if isinstance(exc, SimulationError):            # a run that failed, not a usage error
        return 1, f"quadsym {args.command}: simulation failed: {exc}"
    if isinstance(exc, DiskFullError) or is_disk_full(exc):
        where = exc if isinstance(exc, DiskFullError) else (
            f"no space left on device ({getattr(exc, 'filename', None) or 'while writing'})")
        return 1, f"quadsym {args.command}: error: {where}"
    if (isinstance(exc, QuadsymError) and isinstance(exc, (ValueError, UsageError))) or \
            isinstance(exc, _PATH_ERRORS):
        return 2, f"quadsym {args.command}: error: {exc}"
    return None


def _caused_by_interrupt(exc):
    return any(isinstance(e, KeyboardInterrupt) for e in exception_chain(exc))


def _interrupted(watchdog, line):
    """After Ctrl-C (or SIGTERM, SIGHUP): remove what was being built, end children, print
    one line, exit 128 + the signal's number."""
    import os
    import signal
    from .interrupts import ENDING_SIGNALS, command_line, end_children, exit_code
    from .outputs import abort_open
    for sig in ENDING_SIGNALS:                       # a second signal cannot break the exit
        signal.signal(sig, signal.SIG_IGN)
    watchdog.finish()
    abort_open()
    end_children()
    print(command_line() or line(), file=sys.stderr, flush=True)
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
