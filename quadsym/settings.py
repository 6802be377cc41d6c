"""Settings of a command or a study as a dataclass whose fields carry their unit, meaning and rule.

The loop's parameters have their dataclasses in :mod:`quadsym.params`; a command's own
settings (how many states a check samples, how long it flies, its seed) are a dataclass of
fields made by :func:`setting`.  That one declaration is the home of each setting:

- its default (the field's), unit, meaning and rule (the field's metadata);
- :func:`check` refuses a value that breaks the rule, naming the class, the field, the
  value and the rule (:class:`quadsym.ParameterError`);
- :func:`quadsym.flags.add_settings_flags` makes the command's flags from it (the flag's
  type checks the same rule, its help states the unit and the default), and
  :func:`quadsym.flags.settings_from_args` builds the dataclass from the parsed flags;
- the command records it whole in its output manifest.

This module imports nothing heavy (``CMD --help`` builds the flags without numpy).
"""
import dataclasses
import math
import numbers
import re

from .validation import ParameterError

#: The rules a setting may have: ``"> 0"`` and ``">= 0"`` (finite real numbers),
#: ``"integer >= N"``, ``"in (0, 1)"`` (open interval), or ``None`` (any value of its type).
RULE_INTEGER = re.compile(r"^integer >= (-?\d+)$")
REAL_RULES = ("> 0", ">= 0", "in (0, 1)")


def setting(default, help, unit="", rule=None, flag=None, old_flags=(), cli=True, choices=None,
            required=False, short=None):
    """A dataclass field of a settings class: its default, and its unit, meaning and rule.

    Parameters
    ----------
    default : object
        The default (a number, a string or a tuple).
    help : str
        What the setting means (the flag's help, before its unit and default).
    unit : str
        Its unit ("s", "rad/s", "m", ...; "" for a count or a dimensionless number).
    rule : str, optional
        ``"> 0"``, ``">= 0"``, ``"in (0, 1)"`` or ``"integer >= N"``; None: not checked.
    flag : str, optional
        The command-line flag; default ``--`` and the field name with ``-`` for ``_``.
    old_flags : tuple of str
        Earlier spellings of the flag, still accepted for one release with a one-line
        deprecation notice (:func:`quadsym.flags.add_deprecated_alias`).
    cli : bool
        Whether the command has a flag for it (False: settable from Python only).
    choices : tuple, optional
        The accepted values (the flag's choices; :func:`check` refuses any other).
    required : bool
        The flag must be given (its default serves the Python API only).
    short : str, optional
        A one-letter spelling of the flag besides ``flag`` (e.g. ``"-n"``).

    Returns
    -------
    dataclasses.Field
        The field, with this in its metadata.

    Raises
    ------
    quadsym.ParameterError
        ``rule`` is not one of the rules above.
    """
    if rule is not None and rule not in REAL_RULES and not RULE_INTEGER.match(rule):
        raise ParameterError(f"rule = {rule!r} must be one of {REAL_RULES} or 'integer >= N'")
    return dataclasses.field(default=default, metadata=dict(
        help=help, unit=unit, rule=rule, flag=flag, old_flags=tuple(old_flags), cli=cli,
        choices=None if choices is None else tuple(choices), required=required, short=short))


def rule_text(rule):
    """How a message states ``rule``: ``"an integer >= 1"``, ``"a finite number > 0"``.

    Parameters
    ----------
    rule : str
        A rule of :func:`setting`.

    Returns
    -------
    str
        The words after "must be".
    """
    return f"an {rule}" if RULE_INTEGER.match(rule) else f"a finite number {rule}"


def breaking(obj, names=None):
    """The first field of ``obj`` (of ``names``, default all) that breaks its rule or choices.

    Parameters
    ----------
    obj : dataclass instance
        A settings object whose fields come from :func:`setting`.
    names : iterable of str, optional
        The fields to check; default every field with a rule or choices.

    Returns
    -------
    tuple or None
        ``(name, value, "an integer >= 10" or "one of (...)")``, or None if all hold.
    """
    for f in dataclasses.fields(obj):
        if names is not None and f.name not in names:
            continue
        rule, choices = f.metadata.get("rule"), f.metadata.get("choices")
        value = getattr(obj, f.name)
        if breaks(value, rule):
            return f.name, value, rule_text(rule)
        if choices is not None and value not in choices:
            return f.name, value, f"one of {choices}"
    return None


def breaks(value, rule):
    """Whether ``value`` breaks ``rule`` (a rule of :func:`setting`).

    Parameters
    ----------
    value : object
        The value.
    rule : str or None
        The rule.

    Returns
    -------
    bool
        True if the value is not acceptable.
    """
    if rule is None:
        return False
    m = RULE_INTEGER.match(rule)
    if m:
        return not (isinstance(value, numbers.Integral) and not isinstance(value, bool)
                    and value >= int(m.group(1)))
    if not (isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)):
        return True
    return {"> 0": value <= 0, ">= 0": value < 0, "in (0, 1)": not 0 < value < 1}[rule]


def check(obj):
    """Refuse a settings object a field of which breaks its rule.

    Parameters
    ----------
    obj : dataclass instance
        A settings object whose fields come from :func:`setting`.

    Raises
    ------
    quadsym.ParameterError
        ``"LyapunovSettings.samples = 5 must be an integer >= 10"``: the first field that
        breaks its rule.
    """
    from .validation import show
    bad = breaking(obj)
    if bad is not None:
        name, value, what = bad
        unit = {f.name: f.metadata.get("unit") for f in dataclasses.fields(obj)}[name]
        unit = "" if unit in ("", "dimensionless") else f" {unit}"
        raise ParameterError(f"{type(obj).__name__}.{name} = {show(value)}{unit} must be {what}")


def record(obj):
    """``obj`` as the plain dict an output manifest records (field name -> value).

    Parameters
    ----------
    obj : dataclass instance
        A settings object.

    Returns
    -------
    dict
        Field name -> value (tuples as lists, for JSON).
    """
    def plain(v):
        return [plain(x) for x in v] if isinstance(v, (tuple, list)) else v
    return {f.name: plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
