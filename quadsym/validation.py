"""Checks of single parameter values: real numbers, vectors, matrices, choices, flags.

Every check takes the owner (``"Vehicle"``), the field name and the value, returns the
value normalised (``float``, a tuple of floats, ``str``, ``bool``) and otherwise raises
:class:`ParameterError` whose message names ``owner.field``, shows the value and states
the rule.  Bools are not numbers here; complex numbers, strings, None, numpy datetimes and
timedeltas are not real numbers; an integer too large for a float and NaN/Inf are
rejected.  No check emits a warning or lets a TypeError, OverflowError or numpy
floating-point error escape.
"""
from __future__ import annotations

import math
import numbers

from .lazy import lazy_module

np = lazy_module("numpy", __name__)   # numpy loads on first use: `quadsym --help` needs none

from .errors import QuadsymError

#: Longest shown value in a message (longer reprs are cut and say how long they were).
MAX_SHOWN = 80


class ParameterError(QuadsymError, ValueError):
    """A parameter value breaks a rule; the message names field, value and rule."""


def show(value):
    """``repr(value)``, cut to :data:`MAX_SHOWN` characters; never raises.

    Parameters
    ----------
    value : object
        Any value.

    Returns
    -------
    str
        Its one-line repr, at most about :data:`MAX_SHOWN` characters.
    """
    try:
        text = repr(value)
    except ValueError:          # an int beyond sys.get_int_max_str_digits()
        text = f"<int of {value.bit_length()} bits>" if isinstance(value, int) else "<value>"
    except Exception:           # noqa: BLE001 - a broken __repr__ must not hide the rule
        text = f"<{type(value).__name__} object>"
    text = " ".join(text.split())     # one line: numpy prints arrays over several
    if len(text) > MAX_SHOWN:
        text = f"{text[:MAX_SHOWN - 20]}... ({len(text)} characters)"
    return text


def fail(owner, name, value, rule):
    """Raise :class:`ParameterError` ``"owner.name = value rule"``.

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The offending value (shown with :func:`show`).
    rule : str
        The rule it breaks (e.g. ``"must be > 0"``).

    Raises
    ------
    ParameterError
        Always.
    """
    raise ParameterError(f"{owner}.{name} = {show(value)} {rule}")


def _kind(value):
    """``"a bool"``, ``"an ndarray"`` ...: the type of ``value`` with its article."""
    name = "bool" if isinstance(value, (bool, np.bool_)) else type(value).__name__
    return f"{'an' if name[0] in 'aeiou' else 'a'} {name}"


def to_float(value):
    """``value`` as a Python float, or None if it is not a real number (no bools).

    Parameters
    ----------
    value : object
        Any value (int, float, numpy scalar or 0-d array, Fraction ... count as real).

    Returns
    -------
    float or None
        The float (``inf`` for an int too large for a float), or None.
    """
    if type(value) is float:        # the common cases first (numpy's float64 is a subclass)
        return value
    if type(value) is np.float64:
        return float(value)
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    if isinstance(value, (bool, np.bool_, np.timedelta64, np.datetime64)):
        return None
    if not isinstance(value, numbers.Real):   # str, complex, None, Decimal, lists ...
        return None
    try:
        with np.errstate(all="ignore"):
            return float(value)
    except OverflowError:
        return math.inf
    except (TypeError, ValueError):
        return None


def real(owner, name, value):
    """A finite real number (int, float, numpy integer or float, Fraction) as a float.

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The value to check (in the field's unit).

    Returns
    -------
    float
        The value.

    Raises
    ------
    ParameterError
        If it is not a finite real number.
    """
    f = to_float(value)
    if f is None:
        fail(owner, name, value, f"must be a real number (int or float), not {_kind(value)}")
    if not math.isfinite(f):
        fail(owner, name, value, "must be finite (no NaN or Inf, and within the float range)")
    return f


def positive(owner, name, value):
    """A finite real number > 0.

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The value to check (in the field's unit).

    Returns
    -------
    float
        The value.

    Raises
    ------
    ParameterError
        If it is not a finite real number > 0.
    """
    f = real(owner, name, value)
    if not f > 0:
        fail(owner, name, value, "must be > 0")
    return f


def _elements(owner, name, value, n, what):
    if isinstance(value, np.ndarray):
        if value.shape != (n,):
            fail(owner, name, value, f"must have {n} elements ({what}); its shape is {value.shape}")
        return list(value)
    if not isinstance(value, (tuple, list)):
        fail(owner, name, value, f"must be a tuple, list or array of {n} real numbers ({what}), "
                                 f"not {_kind(value)}")
    if len(value) != n:
        fail(owner, name, value, f"must have {n} elements ({what}); it has {len(value)}")
    return list(value)


def vector(owner, name, value, n=3, what="x, y, z"):
    """A tuple of ``n`` finite floats from a tuple, list or 1-d array.

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The value to check (in the field's unit).
    n : int
        Number of elements required.
    what : str
        What the elements are, for a message (e.g. ``"x, y, z"``).

    Returns
    -------
    tuple of float
        The ``n`` elements.

    Raises
    ------
    ParameterError
        If it is not a sequence of ``n`` finite real numbers.
    """
    out = []
    for i, v in enumerate(_elements(owner, name, value, n, what)):
        f = to_float(v)
        if f is None:
            fail(owner, name, value, f"must have {n} real numbers ({what}); element [{i}] "
                                     f"is {_kind(v)}")
        if not math.isfinite(f):
            fail(owner, name, value, f"must be finite (no NaN or Inf); element [{i}] is {f!r}")
        out.append(f)
    return tuple(out)


def positive_vector(owner, name, value, n=3, what="x, y, z"):
    """A tuple of ``n`` finite floats > 0 (:func:`vector`, every element positive).

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The value to check (in the field's unit).
    n : int
        Number of elements required.
    what : str
        What the elements are, for a message (e.g. ``"x, y, z"``).

    Returns
    -------
    tuple of float
        The ``n`` elements.

    Raises
    ------
    ParameterError
        If it is not a sequence of ``n`` finite real numbers > 0.
    """
    out = vector(owner, name, value, n, what)
    if not all(x > 0 for x in out):
        fail(owner, name, value, "must be > 0 in every element")
    return out


def matrix3(owner, name, value):
    """A 3x3 matrix of finite floats (nested tuples/lists or a (3, 3) array) as tuples.

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The value to check (in the field's unit, e.g. kg m^2 for an inertia).

    Returns
    -------
    tuple of tuple of float
        The three rows.

    Raises
    ------
    ParameterError
        If it is not a 3x3 matrix of finite real numbers.
    """
    if isinstance(value, np.ndarray):
        if value.shape != (3, 3):
            fail(owner, name, value, f"must be a 3x3 matrix; its shape is {value.shape}")
        rows = list(value)
    else:
        rows = _elements(owner, name, value, 3, "three rows")
    out = []
    for i, row in enumerate(rows):
        if not isinstance(row, (tuple, list, np.ndarray)):
            fail(owner, name, value, f"must be a 3x3 matrix; row [{i}] is {_kind(row)}")
        out.append(vector(owner, f"{name}[{i}]", row, 3, "three columns"))
    return tuple(out)


def choice(owner, name, value, choices):
    """One of the strings ``choices``.

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The value to check.
    choices : sequence of str
        The allowed strings.

    Returns
    -------
    str
        The value.

    Raises
    ------
    ParameterError
        If it is not one of ``choices``.
    """
    if not (isinstance(value, str) and value in choices):
        fail(owner, name, value, f"must be one of {choices}")
    return str(value)


def flag(owner, name, value):
    """True or False (a bool or numpy bool; numbers are not flags).

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    name : str
        The field named in a message (e.g. ``"m"``).
    value : object
        The value to check.

    Returns
    -------
    bool
        The value.

    Raises
    ------
    ParameterError
        If it is not a bool or numpy bool.
    """
    if not isinstance(value, (bool, np.bool_)):
        fail(owner, name, value, f"must be True or False, not {_kind(value)}")
    return bool(value)


def finite_result(owner, what, value, nonzero=False):
    """Raise if a derived quantity ``value`` (computed from validated fields) is not finite
    (or, with ``nonzero``, is 0: a positive quantity that underflowed).

    ``what`` names the fields, their values and the quantity, e.g.
    ``"omega_max = 1e+200: omega_max^2"``, or is a function returning that text (made
    only when the check fails); the message is ``"owner.what = ... overflows a float"``.

    Parameters
    ----------
    owner : str
        The owner named in a message (e.g. ``"Vehicle"``).
    what : str or callable
        The fields, their values and the quantity, or a function returning that text.
    value : float or array_like
        The derived quantity (in its own unit).
    nonzero : bool
        Also reject a value (or an element) equal to 0.

    Raises
    ------
    ParameterError
        If ``value`` is not finite, or is 0 with ``nonzero``.
    """
    if type(value) is float:        # the common case, without numpy's machinery
        finite, zero = math.isfinite(value), value == 0
    else:
        with np.errstate(all="ignore"):
            arr = np.asarray(value, dtype=float)
            finite, zero = bool(np.all(np.isfinite(arr))), not np.all(arr != 0)
    if finite and not (nonzero and zero):
        return
    text = what() if callable(what) else what
    if not finite:
        raise ParameterError(f"{owner}.{text} overflows a float (it must be finite)")
    raise ParameterError(f"{owner}.{text} underflows to 0 (it must be > 0)")
