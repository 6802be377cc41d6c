"""Small raster charts drawn with Pillow: the campaign's figures without importing matplotlib.

A :class:`Chart` is one PNG: a grid of :class:`Panel` s, sized in inches at
:data:`quadsym.report.DPI` with :data:`quadsym.report.FIXED_MARGINS`, in the font and
colours of the matplotlib figures of the other commands (DejaVu Sans, which matplotlib ships;
its ``C0``/``C1`` colours), drawn at twice the resolution and reduced (smooth lines and
text).  It draws what a campaign's figures need: filled histograms (:meth:`Panel.stairs`),
lines with markers (:meth:`Panel.line`), ticks of at most five values
(:func:`nice_ticks`) labelled exactly (:func:`tick_labels`), axis labels, a centred note and
one legend per chart.  Importing Pillow and drawing both campaign figures takes about
30 ms, against 0.5 s for importing matplotlib alone (docs/performance.md).

Every box it draws (panel frames, tick and axis labels, the legend) is kept in
:attr:`Chart.boxes` in the PNG's pixels, so that a test can check that no label is cut off
or hidden under another panel.
"""
import importlib.util
import math
import os
from pathlib import Path

from .report import DPI, FIXED_MARGINS, fmt

#: matplotlib's default colour cycle, first colours (RGB): the colours of the other figures
COLORS = {"C0": (31, 119, 180), "C1": (255, 127, 14), "C2": (44, 160, 44), "C3": (214, 39, 40)}

#: Sizes in points, as matplotlib's defaults: font, frame and tick widths, tick length and
#: pads, line width and marker diameter.
POINTS = dict(font=10.0, frame=0.8, tick=3.5, tick_pad=3.5, label_pad=4.0, line=1.5, marker=6.0)

#: Drawn at this many times the PNG's resolution, then reduced (antialiasing).
SUPERSAMPLE = 2

_FONTS = {}


def _font_file():
    """DejaVu Sans as matplotlib ships it (found without importing matplotlib), or None."""
    spec = importlib.util.find_spec("matplotlib")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        path = os.path.join(folder, "mpl-data", "fonts", "ttf", "DejaVuSans.ttf")
        if os.path.exists(path):
            return path
    return None


def _font(px):
    """The charts' font at ``px`` pixels (DejaVu Sans; Pillow's own font if it is missing)."""
    from PIL import ImageFont
    px = int(round(px))
    if px not in _FONTS:
        path = _font_file()
        _FONTS[px] = ImageFont.truetype(path, px) if path else ImageFont.load_default(px)
    return _FONTS[px]


def _finite(name, value):
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} = {value!r} must be a finite number")
    return v


def nice_ticks(lo, hi, intervals=4, integer=False):
    """Ticks at round values inside ``[lo, hi]``: at most ``intervals + 1`` of them.

    The step is the smallest of 1, 2, 2.5, 5 and 10 times a power of ten (with ``integer``:
    1, 2, 4, 5 and 10 times a power of ten, at least 1) that cuts ``[lo, hi]`` into at
    most ``intervals`` steps; the ticks are its multiples in ``[lo, hi]``.

    Parameters
    ----------
    lo, hi : float
        The axis's limits, finite, ``lo < hi``.
    intervals : int
        The most steps between ticks (default 4: at most 5 ticks).
    integer : bool
        Integer ticks only (counts).

    Returns
    -------
    list of float
        The ticks, increasing, every one in ``[lo, hi]``: at least 2, except with
        ``integer`` over a range shorter than 2 (then the integers in it, maybe none).

    Raises
    ------
    ValueError
        If a limit is not finite, ``lo >= hi`` or ``intervals < 1``.
    """
    lo, hi = _finite("lo", lo), _finite("hi", hi)
    if not lo < hi:
        raise ValueError(f"lo = {lo!r}, hi = {hi!r}: must have lo < hi")
    if int(intervals) != intervals or intervals < 1:
        raise ValueError(f"intervals = {intervals!r} must be an integer >= 1")
    raw = (hi - lo) / intervals
    scale = 10.0 ** math.floor(math.log10(raw))
    if integer:             # 4, not 2.5: 2.5 x 1 is no integer and 5 is too coarse after 2
        steps = [max(1.0, float(round(s * scale))) for s in (1, 2, 4, 5, 10, 20)]
    else:
        steps = [s * scale for s in (1, 2, 2.5, 5, 10, 20)]
    step = next(s for s in steps if s >= raw * (1 - 1e-9))
    tol = 1e-9 * step
    first = math.ceil(lo / step - 1e-9)
    ticks = []
    k = first
    while k * step <= hi + tol:
        ticks.append(0.0 if k == 0 else k * step)
        k += 1
    return ticks


def tick_labels(values):
    """Tick labels that write each tick exactly, with the fewest digits.

    Parameters
    ----------
    values : sequence of float
        The ticks of one axis.

    Returns
    -------
    list of str
        One label per tick, the same number of decimals for all (the fewest, at most 12,
        with which every label reads back as its tick to 1e-6 of the ticks' span; a tick
        that close to 0 is ``0``): ``0.425``, ``0.450`` (not ``0.42``), ``150``; when
        the largest tick is below 1e-3 or from 1e6 on, the fewest significant figures
        instead (:func:`quadsym.report.fmt`: ``2.8e-5``, ``2.88e-5``).
    """
    values = [float(v) for v in values]
    if not values:
        return []
    tol = 1e-6 * ((max(values) - min(values)) or max(abs(v) for v in values) or 1.0)
    values = [0.0 if abs(v) <= tol else v for v in values]
    big = max(abs(v) for v in values)
    fixed = big == 0 or 1e-3 <= big < 1e6
    for digits in range(13):
        labels = [f"{v:.{digits}f}" if fixed else fmt(v, digits + 1) for v in values]
        if all(abs(float(lab) - v) <= tol for lab, v in zip(labels, values)):
            break
    return labels


def padded(lo, hi, margin=0.05):
    """``(lo, hi)`` widened by ``margin`` of its span on each side (matplotlib's default
    margins); a single value gets +-5 % of itself, or +-0.5 if it is 0.

    Parameters
    ----------
    lo, hi : float
        The data's smallest and largest value, finite, ``lo <= hi``.
    margin : float
        Fraction of ``hi - lo`` added on each side (default 0.05).

    Returns
    -------
    (float, float)
        The limits of an axis that shows the data with that room.

    Raises
    ------
    ValueError
        If a value is not finite or ``lo > hi``.
    """
    lo, hi = _finite("lo", lo), _finite("hi", hi)
    if hi < lo:
        raise ValueError(f"lo = {lo!r}, hi = {hi!r}: must have lo <= hi")
    if hi == lo:
        d = 0.05 * abs(lo) or 0.5
        return lo - d, hi + d
    d = margin * (hi - lo)
    return lo - d, hi + d


class Chart:
    """One PNG of ``nrows`` x ``ncols`` panels.

    Parameters
    ----------
    nrows, ncols : int
        The grid of panels (>= 1).
    figsize : (float, float)
        Width and height, inches (each > 2).
    hgap, wgap : float, optional
        Room between rows and between columns of panels, inches (default: the ``hspace``
        and ``wspace`` of :data:`quadsym.report.FIXED_MARGINS`).
    dpi : float
        Pixels per inch of the PNG (default :data:`quadsym.report.DPI`).

    Attributes
    ----------
    panels : list of Panel
        Row by row.
    boxes : list of dict
        Every frame and text drawn: ``kind`` (``"panel"``, ``"tick"``, ``"xlabel"``,
        ``"ylabel"``, ``"note"``, ``"legend"``), ``panel`` (its index, None for the legend),
        ``text`` and ``box`` ``(x0, y0, x1, y1)`` in the PNG's pixels (y downwards).
    """

    def __init__(self, nrows, ncols, figsize, hgap=None, wgap=None, dpi=DPI):
        from PIL import Image, ImageDraw
        for name, v in (("nrows", nrows), ("ncols", ncols)):
            if int(v) != v or v < 1:
                raise ValueError(f"{name} = {v!r} must be an integer >= 1")
        w, h = (_finite("figsize", v) for v in figsize)
        if not (w > 2 and h > 2):
            raise ValueError(f"figsize = {figsize!r} must be > (2, 2) inches")
        dpi = _finite("dpi", dpi)
        if dpi <= 0:
            raise ValueError(f"dpi = {dpi!r} must be > 0")
        m = FIXED_MARGINS
        hgap = m["hspace"] if hgap is None else _finite("hgap", hgap)
        wgap = m["wspace"] if wgap is None else _finite("wgap", wgap)
        self.dpi, self.scale = dpi, dpi * SUPERSAMPLE     # drawing pixels per inch
        self.size = (int(round(w * dpi)), int(round(h * dpi)))
        self.image = Image.new("RGB", tuple(n * SUPERSAMPLE for n in self.size), "white")
        self.draw = ImageDraw.Draw(self.image, "RGBA")   # RGBA fills blend (alpha)
        pw = (w - m["left"] - m["right"] - wgap * (ncols - 1)) / ncols
        ph = (h - m["top"] - m["bottom"] - hgap * (nrows - 1)) / nrows
        if pw <= 0 or ph <= 0:
            raise ValueError(f"figsize = {figsize!r} leaves no room for {nrows} x {ncols} panels")
        self.boxes, self.panels = [], []
        for i in range(nrows):
            for j in range(ncols):
                x0 = m["left"] + j * (pw + wgap)
                y0 = m["top"] + i * (ph + hgap)
                self.panels.append(Panel(self, len(self.panels), x0, y0, pw, ph))

    def _px(self, points):
        """Drawing pixels of ``points`` (1/72 inch)."""
        return points * self.scale / 72.0

    def _keep(self, kind, panel, text, box):
        """Record a drawn box (drawing pixels) in :attr:`boxes`, in the PNG's pixels."""
        self.boxes.append(dict(kind=kind, panel=panel, text=text,
                               box=tuple(v / SUPERSAMPLE for v in box)))

    def _text(self, xy, s, anchor, kind, panel=None, color=(0, 0, 0)):
        """Draw ``s`` at drawing pixel ``xy`` (Pillow's ``anchor``, e.g. ``"mt"``)."""
        f = _font(self._px(POINTS["font"]))
        self.draw.text(xy, s, font=f, fill=color, anchor=anchor)
        self._keep(kind, panel, s, self.draw.textbbox(xy, s, font=f, anchor=anchor))

    def _vertical_text(self, xy, s, kind, panel=None):
        """Draw ``s`` turned a quarter left, its right edge's middle at ``xy``."""
        from PIL import Image, ImageDraw
        f = _font(self._px(POINTS["font"]))
        x0, y0, x1, y1 = self.draw.textbbox((0, 0), s, font=f, anchor="lt")
        mask = Image.new("L", (int(math.ceil(x1 - x0)) + 2, int(math.ceil(y1 - y0)) + 2), 0)
        ImageDraw.Draw(mask).text((1 - x0, 1 - y0), s, font=f, fill=255, anchor="lt")
        mask = mask.rotate(90, expand=True)
        left, top = int(round(xy[0] - mask.width)), int(round(xy[1] - mask.height / 2))
        self.image.paste((0, 0, 0), (left, top), mask)
        self._keep(kind, panel, s, (left, top, left + mask.width, top + mask.height))

    def legend(self, entries):
        """One legend for the chart, at its top right, its entries in a row.

        Parameters
        ----------
        entries : list of (str, str, str)
            Per entry its label, its colour's name in :data:`COLORS` and its key:
            ``"patch"`` (a filled box, as the histograms) or ``"line"`` (a line with a
            marker).  Empty: no legend.
        """
        if not entries:
            return
        f, em = _font(self._px(POINTS["font"])), self._px(POINTS["font"])
        right = x = self.image.width - 0.5 * em
        y = 0.9 * em                                   # the row's middle
        for label, color, kind in reversed(entries):
            self.draw.text((x, y), label, font=f, fill=(0, 0, 0), anchor="rm")
            x -= self.draw.textlength(label, font=f) + 0.8 * em
            key = (x - 2.0 * em, y - 0.35 * em, x, y + 0.35 * em)
            rgb = COLORS[color]
            if kind == "patch":
                self.draw.rectangle(key, fill=rgb + (140,))      # alpha 0.55, as the bars
            else:
                self._polyline([(key[0], y), (key[2], y)], rgb, self._px(POINTS["line"]))
                self._marker((key[0] + key[2]) / 2, y, rgb)
            x = key[0] - 1.5 * em
        self._keep("legend", None, " ".join(e[0] for e in entries),
                  (x + 1.5 * em, y - 0.6 * em, right, y + 0.6 * em))

    def _polyline(self, points, rgb, width):
        """Straight segments through ``points`` (drawing pixels), ``width`` across whatever
        their slope (Pillow's own wide lines are thinner on slopes), round joints."""
        r = width / 2
        for (x0, y0), (x1, y1) in zip(points, points[1:]):
            d = math.hypot(x1 - x0, y1 - y0) or 1.0
            nx, ny = -(y1 - y0) / d * r, (x1 - x0) / d * r
            self.draw.polygon([(x0 + nx, y0 + ny), (x1 + nx, y1 + ny), (x1 - nx, y1 - ny),
                               (x0 - nx, y0 - ny)], fill=rgb)
        for x, y in points[1:-1]:
            self.draw.ellipse((x - r, y - r, x + r, y + r), fill=rgb)

    def _marker(self, x, y, rgb):
        r = self._px(POINTS["marker"]) / 2
        self.draw.ellipse((x - r, y - r, x + r, y + r), fill=rgb)

    def save(self, path):
        """Write the chart as a PNG of :attr:`size` pixels.

        Parameters
        ----------
        path : str or Path
            The file (overwritten).  Written by us, not by Pillow: on a full disk this
            raises ``OSError(ENOSPC)``, as :func:`quadsym.report.save_figure` does.

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        import io
        path = Path(path)
        buf = io.BytesIO()
        self.image.reduce(SUPERSAMPLE).save(buf, format="png", dpi=(self.dpi, self.dpi),
                                           compress_level=3)   # the fastest here
        path.write_bytes(buf.getvalue())
        return path


class Panel:
    """One panel of a :class:`Chart`: a frame with data limits, ticks and labels.

    Made by :class:`Chart` (see :attr:`Chart.panels`).  Set its limits (:meth:`limits`)
    before drawing data.

    Parameters
    ----------
    chart : Chart
        The chart it is drawn on.
    index : int
        Its place in :attr:`Chart.panels`.
    x0, y0, w, h : float
        Its frame, inches: the top left corner from the chart's, width and height.
    """

    def __init__(self, chart, index, x0, y0, w, h):
        s = chart.scale
        self.chart, self.index = chart, index
        self.frame = (x0 * s, y0 * s, (x0 + w) * s, (y0 + h) * s)
        self.xlim = self.ylim = None

    def limits(self, xlim, ylim):
        """Set the data ranges the frame shows.

        Parameters
        ----------
        xlim, ylim : (float, float)
            ``(lo, hi)``, finite, ``lo < hi``.

        Raises
        ------
        ValueError
            If a limit is not finite or a range is not increasing.
        """
        for name, (lo, hi) in (("xlim", xlim), ("ylim", ylim)):
            lo, hi = _finite(name, lo), _finite(name, hi)
            if not lo < hi:
                raise ValueError(f"{name} = {(lo, hi)!r} must be increasing")
        self.xlim, self.ylim = tuple(map(float, xlim)), tuple(map(float, ylim))

    def to_pixel(self, x, y):
        """Where the data point ``(x, y)`` is drawn.

        Parameters
        ----------
        x, y : float
            Data coordinates (outside the limits: outside the frame).

        Returns
        -------
        (float, float)
            Its pixel on the chart's drawing image (:data:`SUPERSAMPLE` times the PNG's
            pixels, y downwards).

        Raises
        ------
        RuntimeError
            If :meth:`limits` was not set.
        """
        if self.xlim is None:
            raise RuntimeError("Panel.limits must be set before drawing data")
        fx0, fy0, fx1, fy1 = self.frame
        (a, b), (c, d) = self.xlim, self.ylim
        return fx0 + (x - a) / (b - a) * (fx1 - fx0), fy1 - (y - c) / (d - c) * (fy1 - fy0)

    def stairs(self, edges, counts, color, alpha=0.55):
        """A filled histogram, one polygon (overlapping histograms blend once).

        Parameters
        ----------
        edges : sequence of float
            Bin edges, increasing.
        counts : sequence of float
            ``counts[i]`` is drawn over ``[edges[i], edges[i + 1]]``, from 0; one fewer
            than ``edges``.
        color : str
            A name in :data:`COLORS`.
        alpha : float
            Opacity (default 0.55).

        Raises
        ------
        ValueError
            If ``edges`` is not one longer than ``counts``.
        """
        if len(edges) != len(counts) + 1:
            raise ValueError(f"edges has {len(edges)} values, counts {len(counts)}: "
                             "edges must have one more")
        pts = [self.to_pixel(edges[0], 0.0)]
        for i, n in enumerate(counts):
            pts += [self.to_pixel(edges[i], n), self.to_pixel(edges[i + 1], n)]
        pts.append(self.to_pixel(edges[-1], 0.0))
        self.chart.draw.polygon(pts, fill=COLORS[color] + (int(round(255 * alpha)),))

    def line(self, x, y, color):
        """A line with a round marker at each point.

        Parameters
        ----------
        x, y : sequence of float
            The points; a non-finite value leaves its point out and breaks the line there.
        color : str
            A name in :data:`COLORS`.
        """
        rgb, width = COLORS[color], self.chart._px(POINTS["line"])
        run = []
        for xi, yi in list(zip(x, y)) + [(None, None)]:
            if xi is not None and math.isfinite(xi) and math.isfinite(yi):
                run.append(self.to_pixel(xi, yi))
                continue
            self.chart._polyline(run, rgb, width)
            for p in run:
                self.chart._marker(p[0], p[1], rgb)
            run = []

    def note(self, s):
        """Write a note in the frame's middle.

        Parameters
        ----------
        s : str
            The note (e.g. ``"no run"``).
        """
        fx0, fy0, fx1, fy1 = self.frame
        self.chart._text(((fx0 + fx1) / 2, (fy0 + fy1) / 2), s, "mm", "note", self.index)

    def axes(self, xticks, yticks, xlabel="", ylabel=""):
        """Draw the frame, its ticks and the axis labels (after the data, over them).

        Parameters
        ----------
        xticks, yticks : sequence of float
            Data values inside the limits (e.g. :func:`nice_ticks`), ticked outwards and
            labelled by :func:`tick_labels`; empty: none.
        xlabel, ylabel : str
            Below the x tick labels; left of the y tick labels, turned a quarter left.
            Empty: none.
        """
        c, fx0, fy0, fx1, fy1 = self.chart, *self.frame
        lw, tick = max(1, round(c._px(POINTS["frame"]))), c._px(POINTS["tick"])
        c.draw.rectangle(self.frame, outline=(0, 0, 0), width=lw)
        c._keep("panel", self.index, "", self.frame)
        pad = tick + c._px(POINTS["tick_pad"])
        bottom = fy1 + (pad if xticks else 0)
        for v, lab in zip(xticks, tick_labels(xticks)):
            x = self.to_pixel(v, self.ylim[0])[0]
            c.draw.line((x, fy1, x, fy1 + tick), fill=(0, 0, 0), width=lw)
            c._text((x, fy1 + pad), lab, "mt", "tick", self.index)
            bottom = max(bottom, c.boxes[-1]["box"][3] * SUPERSAMPLE)
        left = fx0 - (pad if yticks else 0)
        for v, lab in zip(yticks, tick_labels(yticks)):
            y = self.to_pixel(self.xlim[0], v)[1]
            c.draw.line((fx0 - tick, y, fx0, y), fill=(0, 0, 0), width=lw)
            c._text((fx0 - pad, y), lab, "rm", "tick", self.index)
            left = min(left, c.boxes[-1]["box"][0] * SUPERSAMPLE)
        gap = c._px(POINTS["label_pad"])
        if xlabel:
            c._text(((fx0 + fx1) / 2, bottom + gap), xlabel, "mt", "xlabel", self.index)
        if ylabel:
            c._vertical_text((left - gap, (fy0 + fy1) / 2), ylabel, "ylabel", self.index)
