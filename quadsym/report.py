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
  made without pyplot (no global figure registry, no backend switch, nothing to close),
  its layout chosen at creation: fixed margins (no layout pass, the default) or
  ``layout="constrained"`` (solved once, in the figure's single draw by ``savefig``);
  never a ``tight_layout`` pass on top.
"""
import json
import math
import os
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
        The text (``"-"`` for None, ``"yes"``/``"no"`` for a bool).

    Raises
    ------
    ValueError
        If ``value`` is not a number, None or a sequence of them, or ``sig``,
        ``decimals`` or ``unit`` is invalid.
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
    """A table cell's text with ``|`` escaped and newlines as spaces (one physical row).

    Parameters
    ----------
    text : object
        The cell (converted with ``str``); an already escaped ``|`` is not escaped twice.

    Returns
    -------
    str
        The escaped text, on one line.
    """
    text = str(text)
    return text.replace("\\|", "|").replace("|", "\\|").replace("\r\n", " ").replace("\n", " ")


def md_table(header, rows, align=None, blank=" "):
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
    blank : str
        What an empty cell holds between its separators (default one space, ``|   |``;
        ``""`` gives ``|  |``).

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
        lines.append("| " + " | ".join(escape_cell(c) if str(c) != "" else blank for c in row)
                     + " |")
    return "\n".join(lines) + "\n"


def to_jsonable(obj):
    """``obj`` with numpy types as Python ones and every non-finite float as None (module doc).

    Parameters
    ----------
    obj : object
        Numbers, strings, bools, None, paths, numpy scalars and arrays, and lists, tuples
        and dicts of these (nested).

    Returns
    -------
    object
        The same structure of Python numbers, strings, bools, None, lists and dicts (dict
        keys as ``str``, complex numbers as ``[re, im]``, paths as ``str``).

    Raises
    ------
    ValueError
        If ``obj`` holds anything else.
    """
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
    """JSON text of :func:`to_jsonable` (obj); never a NaN/Infinity token.

    Parameters
    ----------
    obj : object
        What :func:`to_jsonable` accepts.
    indent : int or None
        Indentation of :func:`json.dumps`.

    Returns
    -------
    str
        The JSON text, ending in a newline.
    """
    return json.dumps(to_jsonable(obj), indent=indent, allow_nan=False) + "\n"


def write_json(path, obj, indent=1):
    """Write :func:`json_text` (obj) to ``path``; returns the path.

    Parameters
    ----------
    path : str or Path
        The file to write (overwritten).
    obj : object
        What :func:`to_jsonable` accepts.
    indent : int or None
        Indentation of :func:`json.dumps`.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    path.write_text(json_text(obj, indent))
    return path


def write_text(path, text):
    """Write a Markdown (or other text) report, ending in one newline; returns the path.

    Parameters
    ----------
    path : str or Path
        The file to write (overwritten).
    text : str
        The report (trailing newlines are replaced by one).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    path = Path(path)
    path.write_text(text.rstrip("\n") + "\n")
    return path


#: Margins (inches) of the ``"fixed"`` layout: room for tick labels up to 6 characters
#: and an axis label on the left, the x label below, a title of up to two lines on top.
FIXED_MARGINS = dict(left=0.9, right=0.2, bottom=0.55, top=0.65, hspace=0.3, wspace=0.75)


def figure(nrows=1, ncols=1, figsize=(8, 5), layout="fixed", **subplot_kw):
    """``(fig, axes)``: a pyplot-free Figure and its subplots, laid out once.

    Parameters
    ----------
    nrows, ncols : int
        Subplot grid.
    figsize : (float, float)
        Width and height, inches.
    layout : "fixed" or "constrained"
        ``"fixed"`` (default): margins of :data:`FIXED_MARGINS` (inches) set at creation,
        no layout pass at all (the cheapest: reproduce's figures take 40 % less time than
        with one tight_layout each, tests/benchmarks/bench_plots.py).  ``"constrained"``:
        matplotlib's constrained layout, solved once in the one draw of :func:`save_figure`,
        for figures whose decorations vary (colour bars, many panels).
    **subplot_kw : object
        Passed to :meth:`matplotlib.figure.Figure.subplots` (``sharex`` ...).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure.
    axes : matplotlib.axes.Axes or numpy.ndarray
        Its subplot, or an array of them (``nrows`` x ``ncols``).

    Raises
    ------
    ValueError
        If ``layout`` is unknown or ``figsize`` is not larger than 2 x 2 inches.
    """
    from matplotlib.figure import Figure
    if layout not in ("fixed", "constrained"):
        raise ValueError(f"layout = {layout!r} must be 'fixed' or 'constrained'")
    w, h = figsize
    if not (w > 2 and h > 2):
        raise ValueError(f"figsize = {figsize!r} must be > (2, 2) inches")
    if layout == "constrained":
        fig = Figure(figsize=figsize, layout="constrained")
    else:
        m = FIXED_MARGINS
        fig = Figure(figsize=figsize)
        fig.subplots_adjust(left=m["left"] / w, right=1 - m["right"] / w, bottom=m["bottom"] / h,
                            top=1 - m["top"] / h, hspace=m["hspace"] * nrows / h,
                            wspace=m["wspace"] * ncols / w)
    return fig, fig.subplots(nrows, ncols, **subplot_kw)


def save_figure(fig, path, dpi=DPI):
    """Draw ``fig`` once into a PNG at ``path`` (the layout is solved in this one draw).

    The figure is not cleared afterwards (``Figure.clear`` rebuilds every axis's ticks only
    to drop them, a third of the cost of a small figure): no pyplot registry holds it, and
    the garbage collector frees it once it is no longer referenced (the figure and its
    canvas refer to each other, so not at once).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure to draw.
    path : str or Path
        The PNG file to write (overwritten).
    dpi : float
        Resolution, dots per inch (default :data:`DPI`).

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    return write_png(path, lambda buf: fig.savefig(buf, dpi=dpi, format="png"))


def write_png(path, render):
    """Write the PNG that ``render(buffer)`` writes into an in-memory buffer to ``path``.

    Written by us, not by PIL: on a full disk PIL's own writer fails with an
    AttributeError ('_idat' object has no attribute 'fileno'); this raises ENOSPC.

    Parameters
    ----------
    path : str or Path
        The PNG file to write (overwritten).
    render : callable
        Called with a binary file object (``io.BytesIO``) to write the PNG into.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    import io
    path = Path(path)
    buf = io.BytesIO()
    render(buf)
    path.write_bytes(buf.getvalue())
    return path


def _warm_up():
    """Draw one tiny log-scale figure in memory: matplotlib's first draw loads the fonts and
    the mathtext parser of log-tick labels (~0.4 s), which a forked child then inherits."""
    import io
    fig, ax = figure(figsize=(2.5, 2.5))
    ax.semilogy([1.0, 2.0], [1e-3, 1.0])
    ax.set_title("t (s)")
    fig.savefig(io.BytesIO(), format="png", dpi=20)


class BackgroundFigures:
    """Draw figures in a forked child process while the caller goes on with other work.

    ``BackgroundFigures(tasks)`` starts one child (:class:`quadsym.background.Background`:
    ``os.fork``, so it shares the caller's trajectories without copying them) that calls
    every task (a callable that draws and saves its figures) in order; :meth:`wait` returns
    once it has ended, and raises :class:`RuntimeError` with the child's traceback if a task
    failed (``OSError(ENOSPC)`` if the device filled up).  Where fork is missing or the
    machine has one CPU, the tasks run at :meth:`wait` instead.  Use it as a context
    manager: leaving the block early (an error, Ctrl-C) ends the child, so no process
    outlives the command and no figure is half-written after it.

    Parameters
    ----------
    tasks : iterable of callable
        Callables without arguments, each drawing and saving its figures, called in order.
    """

    def __init__(self, tasks):
        from .background import Background
        self._tasks, self._bg = list(tasks), None
        if not self._tasks:
            return
        if hasattr(os, "fork") and (os.cpu_count() or 1) > 1:
            _warm_up()      # fonts and the mathtext parser loaded once, before the fork
        tasks = self._tasks

        def draw():
            for task in tasks:
                task()
        self._bg = Background(draw, "drawing figures")

    @property
    def pid(self):
        """The drawing child's pid (None: no child, or it has ended)."""
        return None if self._bg is None else self._bg.pid

    def wait(self):
        """Block until every figure is drawn (here, if there is no child).

        Raises
        ------
        RuntimeError
            If a task failed in the child (the message has its traceback).
        """
        if self._bg is not None:
            bg, self._bg = self._bg, None
            try:
                bg.result()
            finally:
                bg.close()

    def close(self):
        """End the child if it is still drawing (after an error or an interrupt)."""
        if self._bg is not None:
            self._bg.close()
            self._bg = None
        self._tasks = []

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            self.wait()
        self.close()
        return False
