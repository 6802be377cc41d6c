"""Small raster charts drawn with Pillow: the campaign's figures without importing matplotlib.

A :class:`Chart` is one PNG: a grid of :class:`Panel` s, sized in inches at
:data:`quadsym.report.DPI` with :data:`quadsym.report.FIXED_MARGINS`, in the font and
colours of the matplotlib figures of the other commands (DejaVu Sans, which matplotlib ships;
its ``C0``/``C1`` colours), drawn at twice the resolution and reduced (smooth lines and
text).  It draws what a campaign's figures need: filled histograms (:meth:`Panel.stairs`),
lines with markers (:meth:`Panel.line`), ticks of at most five values
(:func:`quadsym.ticks.nice_ticks`) labelled exactly (:func:`quadsym.ticks.tick_labels`), axis labels, a centred note and
one legend per chart.  Importing Pillow and drawing both campaign figures takes about
30 ms, against 0.5 s for importing matplotlib alone (docs/performance.md).

Every box it draws (panel frames, tick and axis labels, the legend) is kept in
:attr:`Chart.boxes` in the PNG's pixels, so that a test can check that no label is cut off
or hidden under another panel.
"""
import importlib.util
import math
import os
from numbers import Integral, Real

from .report import DPI, FIXED_MARGINS, write_png
from . import validation as V
from .ticks import tick_labels

#: matplotlib's default colour cycle, first colours (RGB): the colours of the other figures
COLORS = {"C0": (31, 119, 180), "C1": (255, 127, 14), "C2": (44, 160, 44), "C3": (214, 39, 40)}

#: Sizes in points, as matplotlib's defaults: font, frame and tick widths, tick length and
#: pads, line width and marker diameter.
POINTS = dict(font=10.0, frame=0.8, tick=3.5, tick_pad=3.5, label_pad=4.0, line=1.5, marker=6.0)

#: Drawn at this many times the PNG's resolution, then reduced (antialiasing).
SUPERSAMPLE = 2

#: Keys of a legend entry: a filled box (histograms) or a line with a marker.
LEGEND_KEYS = ("patch", "line")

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


def _pair(owner, name, value):
    """``value`` as two finite floats (a range or a size)."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        V.fail(owner, name, value, "must be a pair of finite numbers")
    return tuple(V.real(owner, name, v) for v in value)


def _color(owner, value):
    if not isinstance(value, str) or value not in COLORS:
        V.fail(owner, "color", value, f"must be one of {', '.join(COLORS)}")
    return COLORS[value]


def _clip(p0, p1, box):
    """The part of the segment p0-p1 inside ``box`` (x0, y0, x1, y1), or None (Liang-Barsky)."""
    (x0, y0), (x1, y1) = p0, p1
    dx, dy = x1 - x0, y1 - y0
    lo, hi = 0.0, 1.0
    for p, q in ((-dx, x0 - box[0]), (dx, box[2] - x0), (-dy, y0 - box[1]), (dy, box[3] - y0)):
        if p == 0:
            if q < 0:
                return None
        else:
            t = q / p
            if p < 0:
                lo = max(lo, t)
            else:
                hi = min(hi, t)
    if lo > hi:
        return None
    return (x0 + lo * dx, y0 + lo * dy), (x0 + hi * dx, y0 + hi * dy)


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
            if isinstance(v, bool) or not isinstance(v, Integral) or v < 1:
                V.fail("Chart", name, v, "must be an integer >= 1")
        w, h = _pair("Chart", "figsize", figsize)
        if not (w > 2 and h > 2):
            V.fail("Chart", "figsize", figsize, "must be > (2, 2) inches")
        dpi = V.real("Chart", "dpi", dpi)
        if dpi <= 0:
            V.fail("Chart", "dpi", dpi, "must be > 0")
        m = FIXED_MARGINS
        hgap = m["hspace"] if hgap is None else V.real("Chart", "hgap", hgap)
        wgap = m["wspace"] if wgap is None else V.real("Chart", "wgap", wgap)
        for name, v in (("hgap", hgap), ("wgap", wgap)):
            if v < 0:
                V.fail("Chart", name, v, "must be >= 0 inches")
        self.dpi, self.scale = dpi, dpi * SUPERSAMPLE     # drawing pixels per inch
        self.size = (int(round(w * dpi)), int(round(h * dpi)))
        self.image = Image.new("RGB", tuple(n * SUPERSAMPLE for n in self.size), "white")
        self.draw = ImageDraw.Draw(self.image, "RGBA")   # RGBA fills blend (alpha)
        pw = (w - m["left"] - m["right"] - wgap * (ncols - 1)) / ncols
        ph = (h - m["top"] - m["bottom"] - hgap * (nrows - 1)) / nrows
        if pw <= 0 or ph <= 0:
            V.fail("Chart", "figsize", figsize, f"leaves no room for {nrows} x {ncols} panels")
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
            Per entry its label, its colour's name in :data:`COLORS` and its key
            (:data:`LEGEND_KEYS`): ``"patch"`` (a filled box, as the histograms) or
            ``"line"`` (a line with a marker).  Empty: no legend.

        Raises
        ------
        quadsym.validation.ParameterError
            If a colour or a key is unknown.
        """
        if not entries:
            return
        for label, color, kind in entries:
            _color("Chart.legend", color)
            if kind not in LEGEND_KEYS:
                V.fail("Chart.legend", "kind", kind, f"must be one of {', '.join(LEGEND_KEYS)}")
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
            The file (overwritten), through :func:`quadsym.report.write_png` (ENOSPC on a
            full disk).

        Returns
        -------
        pathlib.Path
            ``path``.
        """
        image = self.image.reduce(SUPERSAMPLE)
        return write_png(path, lambda buf: image.save(buf, format="png", dpi=(self.dpi, self.dpi),
                                                      compress_level=3))   # the fastest here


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
        Its frame, inches: the top left corner from the chart's, width and height (on
        whole pixels of the PNG, so that its lines are sharp).

    Attributes
    ----------
    frame : (float, float, float, float)
        The frame's corners (x0, y0, x1, y1) on the drawing image (:data:`SUPERSAMPLE`
        times the PNG's pixels); data are drawn inside it only.
    """

    def __init__(self, chart, index, x0, y0, w, h):
        d, s = chart.dpi, SUPERSAMPLE
        self.chart, self.index = chart, index
        self.frame = tuple(float(round(v * d) * s) for v in (x0, y0, x0 + w, y0 + h))
        self.xlim = self.ylim = None

    def limits(self, xlim, ylim):
        """Set the data ranges the frame shows.

        Parameters
        ----------
        xlim, ylim : (float, float)
            ``(lo, hi)``, finite, ``lo < hi``.

        Raises
        ------
        quadsym.validation.ParameterError
            If a limit is not finite or a range is not increasing.
        """
        lims = []
        for name, value in (("xlim", xlim), ("ylim", ylim)):
            lo, hi = _pair("Panel.limits", name, value)
            if not lo < hi:
                V.fail("Panel.limits", name, value, "must be increasing")
            lims.append((lo, hi))
        self.xlim, self.ylim = lims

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
        """A filled histogram, one polygon (overlapping histograms blend once), cut at the
        frame.

        Parameters
        ----------
        edges : sequence of float
            Bin edges, finite and increasing.
        counts : sequence of float
            ``counts[i] >= 0`` is drawn over ``[edges[i], edges[i + 1]]``, from 0; one
            fewer than ``edges``.
        color : str
            A name in :data:`COLORS`.
        alpha : float
            Opacity, in [0, 1] (default 0.55).

        Raises
        ------
        quadsym.validation.ParameterError
            If ``edges`` is not one longer than ``counts``, not finite and increasing, a
            count is negative or not finite, or ``color`` or ``alpha`` is bad.
        """
        rgb = _color("Panel.stairs", color)
        alpha = V.real("Panel.stairs", "alpha", alpha)
        if not 0 <= alpha <= 1:
            V.fail("Panel.stairs", "alpha", alpha, "must be in [0, 1]")
        edges = [V.real("Panel.stairs", "edges", e) for e in edges]
        counts = [V.real("Panel.stairs", "counts", n) for n in counts]
        if len(edges) != len(counts) + 1:
            V.fail("Panel.stairs", "edges", edges, f"has {len(edges)} values and counts "
                   f"{len(counts)}: edges must have one more")
        if any(b <= a for a, b in zip(edges, edges[1:])):
            V.fail("Panel.stairs", "edges", edges, "must be increasing")
        if any(n < 0 for n in counts):
            V.fail("Panel.stairs", "counts", counts, "must be >= 0")
        fx0, fy0, fx1, fy1 = self.frame

        def at(x, y):                   # clamped to the frame: the step outline cut at it
            px, py = self.to_pixel(x, y)  # (a polygon covers its last row and column)
            return min(max(px, fx0), fx1 - 1), min(max(py, fy0), fy1 - 1)
        pts = [at(edges[0], 0.0)]
        for i, n in enumerate(counts):
            pts += [at(edges[i], n), at(edges[i + 1], n)]
        pts.append(at(edges[-1], 0.0))
        self.chart.draw.polygon(pts, fill=rgb + (int(round(255 * alpha)),))

    def line(self, x, y, color):
        """A line with a round marker at each point, cut at the frame (a marker only for a
        point inside it or on its edge).

        Parameters
        ----------
        x, y : sequence of float
            The points, as many of each; a non-finite value leaves its point out and
            breaks the line there.
        color : str
            A name in :data:`COLORS`.

        Raises
        ------
        quadsym.validation.ParameterError
            If ``x`` and ``y`` differ in length or ``color`` is unknown.
        """
        rgb = _color("Panel.line", color)
        x, y = [float(v) for v in x], [float(v) for v in y]
        if len(x) != len(y):
            V.fail("Panel.line", "x", x, f"has {len(x)} values and y {len(y)}: they must have as many")
        c, width = self.chart, self.chart._px(POINTS["line"])
        box = (self.frame[0], self.frame[1], self.frame[2] - 1, self.frame[3] - 1)
        pts = [self.to_pixel(a, b) if math.isfinite(a) and math.isfinite(b) else None
               for a, b in zip(x, y)]
        for p0, p1 in zip(pts, pts[1:]):
            seg = None if p0 is None or p1 is None else _clip(p0, p1, box)
            if seg is not None:
                c._polyline(list(seg), rgb, width)
        f = self.frame
        for p in pts:                   # a point on the frame's edge keeps its whole marker
            if p is not None and f[0] <= p[0] <= f[2] and f[1] <= p[1] <= f[3]:
                c._marker(p[0], p[1], rgb)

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
            Data values inside the limits (e.g. :func:`quadsym.ticks.nice_ticks`), ticked
            outwards and labelled by :func:`quadsym.ticks.tick_labels`; empty: none.
        xlabel, ylabel : str
            Below the x tick labels; left of the y tick labels, turned a quarter left.
            Empty: none.

        Raises
        ------
        quadsym.validation.ParameterError
            If a tick is not a number inside the limits.
        """
        c, fx0, fy0, fx1, fy1 = self.chart, *self.frame
        for name, ticks, (lo, hi) in (("xticks", xticks, self.xlim), ("yticks", yticks, self.ylim)):
            tol = 1e-9 * (hi - lo)
            bad = [v for v in ticks if isinstance(v, bool) or not isinstance(v, Real)
                   or not lo - tol <= v <= hi + tol]
            if bad:
                V.fail("Panel.axes", name, list(ticks), f"has {bad[0]!r}, not inside the limits {(lo, hi)!r}")
        # one PNG pixel wide (0.8 pt at 110 dpi), on whole pixels: sharp on every side
        lw, tick = SUPERSAMPLE, c._px(POINTS["tick"])
        c.draw.rectangle((fx0, fy0, fx1 - 1, fy1 - 1), outline=(0, 0, 0), width=lw)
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
