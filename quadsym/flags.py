"""The flag library of the ``quadsym`` command: number types and flags built from fields.

Every subcommand (``simulate`` and ``reproduce`` here, ``campaign``, ``export-c``, ``sil``,
``lyapunov``, ``linearize``, ``precision``, ``params`` through the entry-point group
``quadsym.commands``) builds its parser from these, so a flag that sets a parameter takes
its default, unit and meaning from the dataclass field (:func:`param_help`) and a number
type names the value and its rule in one line (exit code 2).  The host that parses the
command line and runs the command is :mod:`quadsym.cli`; the flags that read a parameter
file are :mod:`quadsym.params_flags`.

This module imports neither numpy nor CasADi (``quadsym --help`` and ``CMD --help`` stay
fast): :mod:`quadsym.params` is imported when a flag first needs a default.
"""
import argparse

from .params_flags import TypedValue


def _p():
    """quadsym.params, imported when first needed: importing this module stays cheap, so
    :func:`main` has its interrupt handling in place before numpy and CasADi load."""
    from . import params
    return params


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


def real_type(rule, words, name):
    """An argparse type: a real number that keeps ``rule`` (the message names the value and
    the rule; the rule is :func:`quadsym.settings.breaks`'s, its one home).

    Parameters
    ----------
    rule : str
        ``"> 0"``, ``">= 0"`` or ``"in (0, 1)"`` (:func:`quadsym.settings.setting`).
    words : str
        How the message states the rule (``"a finite number > 0"``).
    name : str
        The type's ``__name__`` (argparse and the help checks read it).

    Returns
    -------
    callable
        ``parse(text) -> float``, raising ``argparse.ArgumentTypeError`` for a bad value.
    """
    from .settings import breaks

    def parse(text):
        try:
            val = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if breaks(val, rule):
            raise argparse.ArgumentTypeError(f"{text!r} must be {words}")
        return val
    parse.__name__ = parse.__qualname__ = name
    parse.__doc__ = f"An argparse type: a float that is {words} (``{rule}``)."
    return parse


#: The argparse types of the real-number rules: a finite float > 0, >= 0, or in (0, 1).
positive_float = real_type("> 0", "a finite number > 0", "positive_float")
nonnegative_float = real_type(">= 0", "a finite number >= 0", "nonnegative_float")
open_unit_interval = real_type("in (0, 1)", "a number in (0, 1)", "open_unit_interval")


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


class DeprecatedFlag(argparse.Action):
    """An earlier spelling of a flag: it still works for one release, and says once, on one
    line, which flag replaces it (hidden from ``--help``).

    Parameters
    ----------
    option_strings : list of str
        The old spelling (argparse passes it).
    dest : str
        The attribute the new flag sets.
    new : str
        The flag that replaces it.
    convert : callable, optional
        Turns the old flag's value into the new one's (default: the same value); a result of
        None leaves the attribute as it is (an old value that asked for nothing).
    advice : callable, optional
        ``advice(value) -> str``: what to write instead, when it is not just ``new``.
    kw : dict
        The rest of argparse's keyword arguments (``type``, ``choices``, ``nargs``, ...).
    """

    def __init__(self, option_strings, dest, new=None, convert=None, advice=None, **kw):
        self.new, self.convert, self.advice = new, convert, advice
        super().__init__(option_strings, dest, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        import sys
        instead = self.advice(values) if self.advice else f"use {self.new}"
        print(f"{parser.prog}: {option_string} is deprecated, {instead} (the old spelling "
              "is removed in the next release)", file=sys.stderr)
        value = self.convert(values) if self.convert else values
        if value is not None:
            setattr(namespace, self.dest, value)


def add_deprecated_alias(p, old, new, dest, convert=None, advice=None, **kw):
    """Keep flag ``old`` working as ``new`` for one release, with a one-line notice.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser.
    old : str
        The earlier spelling (e.g. ``"--samples"``).
    new : str
        The flag that replaces it (e.g. ``"--states-per-domain"``).
    dest : str
        The attribute both set.
    convert : callable, optional
        Old value -> new value (e.g. ``"hybrid"`` -> True; None: leave the new flag's value);
        default: unchanged.
    advice : callable, optional
        ``advice(value) -> str``: what to write instead (default ``"use NEW"``).
    kw : dict
        ``type``, ``choices``, ``nargs`` of the old flag.
    """
    p.add_argument(old, dest=dest, action=DeprecatedFlag, new=new, convert=convert, advice=advice,
                   default=argparse.SUPPRESS, help=argparse.SUPPRESS, **kw)


def _rule_type(rule):
    """The argparse type that checks a rule of :func:`quadsym.settings.setting`."""
    from .settings import RULE_INTEGER
    m = RULE_INTEGER.match(rule or "")
    if m:
        return integer_at_least(int(m.group(1)))
    return {"> 0": positive_float, ">= 0": nonnegative_float, "in (0, 1)": open_unit_interval,
            None: None}[rule]


def add_settings_flags(p, cls, skip=()):
    """Add a flag for every field of the settings dataclass ``cls`` (:mod:`quadsym.settings`).

    Each flag's default is the field's, its type checks the field's rule, its help says what
    it is, its unit and its default; earlier spellings stay as deprecated aliases.

    Parameters
    ----------
    p : argparse.ArgumentParser
        The (sub)command's parser.
    cls : type
        A dataclass whose fields come from :func:`quadsym.settings.setting`.
    skip : collection of str
        Fields the command sets otherwise (no flag).
    """
    import dataclasses
    for f in dataclasses.fields(cls):
        md = f.metadata
        if not md.get("cli", False) or f.name in skip:
            continue
        flag = md["flag"] or "--" + f.name.replace("_", "-")
        unit = md["unit"]
        shown = "required" if md.get("required") else f"default {_format_default(f.default)}"
        text = f"{md['help']}{', ' + unit if unit else ''} ({shown})"
        kind = _rule_type(md["rule"])
        if kind is None and not isinstance(f.default, str) and md.get("choices") is None:
            kind = type(f.default)
        names = [md["short"], flag] if md.get("short") else [flag]
        extra = dict(choices=md["choices"]) if md.get("choices") is not None else {}
        if md.get("required"):
            extra["required"] = True
        else:
            extra["default"] = f.default
        p.add_argument(*names, dest=f.name, type=kind, help=text.replace("%", "%%"), **extra)
        for old in md["old_flags"]:
            add_deprecated_alias(p, old, flag, f.name, type=kind,
                                 **{k: v for k, v in extra.items() if k == "choices"})


def settings_from_args(cls, args, **values):
    """The settings dataclass ``cls`` from parsed flags (:func:`add_settings_flags`).

    Parameters
    ----------
    cls : type
        The settings dataclass.
    args : argparse.Namespace
        The parsed flags; a field without a flag keeps its default.
    values : dict
        Fields the command sets otherwise (e.g. ``rate_hz`` from the parameter file).

    Returns
    -------
    object
        ``cls(...)``.
    """
    import dataclasses
    kw = {f.name: getattr(args, f.name) for f in dataclasses.fields(cls) if hasattr(args, f.name)}
    kw.update(values)
    return cls(**kw)
