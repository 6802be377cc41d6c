"""The one report writer of every command: numbers, Markdown tables, JSON, figures.

Policies (one each, used by ``reproduce``, ``lyapunov``, ``linearize``, ``sil`` and the
campaign):

- **Numbers in text** (:func:`fmt`) are rounded to what they mean: ``sig`` significant
  figures (default 4) or ``decimals`` fixed decimals, an optional unit; ``None`` prints as
  ``-``, a non-finite float as ``inf``, ``-inf`` or ``nan``, a bool as ``yes``/``no``.  So no
  ``2.1430000000000002`` and no 16-digit margins in a report.
- **Markdown tables** (:func:`md_table`) escape their cells: ``|`` becomes ``\\|`` and a
  newline a space, so a cell such as ``|p - p_d|`` cannot split its row (CommonMark with the
  GFM table extension, as rendered by markdown-it-py).
- **JSON** (:func:`to_jsonable`, :func:`json_text`): full precision (JSON is for machines),
  numpy scalars and arrays as Python numbers and lists, complex numbers as ``[re, im]``, and
  **every non-finite float as ``null``**.  The convention: ``null`` in a numeric field means
  "not a finite number": not reached / not settled (convergence and settling times),
  infinite (a gain margin with no phase crossover), or undefined; the Markdown report of the
  same run says which (``inf``, ``not settled``, ``-``).  ``allow_nan=False`` guarantees that
  no ``NaN``/``Infinity`` token (invalid JSON) is ever written.
- **Figures** (:func:`figure`, :func:`save_figure`): a :class:`matplotlib.figure.Figure`
  made without pyplot (no global figure registry, no backend switch, nothing to close) with
  ``layout="constrained"`` chosen at creation, so the layout is solved once, when the figure
  is drawn by its single ``savefig``; never a ``tight_layout`` pass on top.
"""
import json
import math
from numbers import Integral, Real
from pathlib import Path

import numpy as np

#: dots per inch of every PNG a command writes
DPI = 110


def _check_int(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise ValueError(f"{name} = {value!r} must be an integer >= {minimum}")


def fmt(value, sig=4, decimals=None, unit=None):
    """One number (or a sequence of them) as text, rounded to what it means.

    Parameters
    ----------
    value : float, int, bool, complex, None, or a sequence of these
        A sequence is formatted element by element and joined by ``", "``.
    sig : int
        Significant figures (>= 1) when ``decimals`` is None.
    decimals : int, optional
        Fixed number of decimals (>= 0) instead of significant figures (e.g. times in s).
    unit : str, optional
        Appended after a space (not after ``-``).

    Returns
    -------
    str
    """
    _check_int("sig", sig, 1)
    if decimals is not None:
        _check_int("decimals", decimals, 0)
    if unit is not None and not isinstance(unit, str):
        raise ValueError(f"unit = {unit!r} must be a string or None")
    if isinstance(value, (list, tuple, np.ndarray)):
        return ", ".join(fmt(v, sig, decimals) for v in np.asarray(value, dtype=object).ravel()) \
            + (f" {unit}" if unit else "")
    if value is None:
        return "-"
    if isinstance(value, (bool, np.bool_)):
        text = "yes" if value else "no"
    elif isinstance(value, (Integral, np.integer)):
        text = str(int(value))
    elif isinstance(value, (complex, np.complexfloating)):
        re, im = fmt(float(value.real), sig, decimals), fmt(float(value.imag), sig, decimals)
        text = f"{re}{im if im.startswith('-') else '+' + im}j"
    elif isinstance(value, (Real, np.floating)):
        v = float(value)
        if math.isnan(v):
            text = "nan"
        elif math.isinf(v):
            text = "inf" if v > 0 else "-inf"
        elif decimals is not None:
            text = f"{v:.{decimals}f}"
        else:
            text = f"{v:.{sig}g}"
            if "e" in text:      # 1.5e-05 -> 1.5e-5, 2e+03 -> 2e3
                mant, exp = text.split("e")
                text = f"{mant}e{int(exp)}"
    else:
        raise ValueError(f"value = {value!r} ({type(value).__name__}) is not a number, None or "
                         "a sequence of numbers")
    return text if unit is None else f"{text} {unit}"


def escape_cell(text):
    """A table cell's text with ``|`` escaped and newlines as spaces (one physical row)."""
    text = str(text)
    return text.replace("\\|", "|").replace("|", "\\|").replace("\r\n", " ").replace("\n", " ")


def md_table(header, rows, align=None):
    """A Markdown (GFM) table whose cells are escaped (:func:`escape_cell`).

    Parameters
    ----------
    header : sequence of str
        Column titles.
    rows : sequence of sequences
        One sequence of cells per row, each of ``len(header)`` cells (str; numbers are
        formatted by the caller with :func:`fmt`).
    align : sequence of "l", "r", "c" or "", optional
        Column alignment (default left).

    Returns
    -------
    str
        The table, one line per row, ending in a newline.
    """
    header = list(header)
    if not header:
        raise ValueError("header = [] must name at least one column")
    n = len(header)
    align = [""] * n if align is None else list(align)
    if len(align) != n or any(a not in ("", "l", "r", "c") for a in align):
        raise ValueError(f"align = {align!r} must hold {n} of 'l', 'r', 'c', ''")
    rule = {"": "---", "l": ":---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(escape_cell(h) for h in header) + " |",
             "|" + "|".join(rule[a] for a in align) + "|"]
    for i, row in enumerate(rows):
        row = list(row)
        if len(row) != n:
            raise ValueError(f"rows[{i}] has {len(row)} cells, must have {n} (one per column of "
                             f"the header {header!r})")
        lines.append("| " + " | ".join(escape_cell(c) if str(c) != "" else " " for c in row)
                     + " |")
    return "\n".join(lines) + "\n"


def to_jsonable(obj):
    """``obj`` with numpy types as Python ones and every non-finite float as None (module doc)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (Integral, np.integer)):
        return int(obj)
    if isinstance(obj, (complex, np.complexfloating)):
        return [to_jsonable(float(obj.real)), to_jsonable(float(obj.imag))]
    if isinstance(obj, (Real, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, Path):
        return str(obj)
    raise ValueError(f"cannot write {obj!r} ({type(obj).__name__}) as JSON: not a number, "
                     "string, bool, None, list or dict")


def json_text(obj, indent=1):
    """JSON text of :func:`to_jsonable` (obj); never a NaN/Infinity token."""
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False) + "\n"


def write_json(path, obj, indent=1):
    """Write :func:`json_text` (obj) to ``path``; returns the path."""
    path = Path(path)
    path.write_text(json_text(obj, indent))
    return path


def write_text(path, text):
    """Write a Markdown (or other text) report, ending in one newline; returns the path."""
    path = Path(path)
    path.write_text(text.rstrip("\n") + "\n")
    return path


def figure(nrows=1, ncols=1, figsize=(8, 5), **subplot_kw):
    """``(fig, axes)``: a pyplot-free Figure with ``layout="constrained"`` and its subplots.

    ``subplot_kw`` goes to :meth:`matplotlib.figure.Figure.subplots` (``sharex`` ...).
    """
    from matplotlib.figure import Figure
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **subplot_kw)


def save_figure(fig, path, dpi=DPI):
    """Draw ``fig`` once into a PNG at ``path`` (the layout is solved in this one draw)."""
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    fig.clear()
    return path
