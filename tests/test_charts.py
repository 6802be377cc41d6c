"""quadsym.ticks and quadsym.charts: round ticks, limits, and PNGs whose pixels are where
the data say.

Oracles: properties of round ticks checked over 20,000 random ranges, hand-computed
values, and the pixels of the written PNG against the panel geometry computed here by hand.
"""
import math
import re

import numpy as np
import pytest
from PIL import Image

from quadsym import charts
from quadsym import ticks as T

WHITE = (255, 255, 255)


def _smaller_steps(step, integer):
    """Every allowed step below ``step`` (STEPS times powers of ten; integers >= 1 with
    ``integer``), nearest first."""
    e = math.floor(math.log10(step) + 1e-9)
    cands = sorted({m * 10.0 ** k for m in T.STEPS for k in (e - 1, e)}, reverse=True)
    out = [c for c in cands if c < step * (1 - 1e-9)]
    if integer:
        out = [c for c in out if c >= 1 and abs(c - round(c)) < 1e-9]
    return out


def test_nice_ticks_are_round_evenly_spaced_inside_the_range_and_the_finest_allowed():
    rng = np.random.default_rng(1)
    for _ in range(20_000):
        lo = rng.uniform(-100, 100) * 10.0 ** rng.integers(-6, 6)
        hi = lo + rng.uniform(0.01, 100) * 10.0 ** rng.integers(-6, 6)
        integer = bool(rng.integers(2))
        t = T.nice_ticks(lo, hi, integer=integer)
        span = hi - lo
        assert len(t) <= 5 and all(lo - 1e-9 * span <= x <= hi + 1e-9 * span for x in t)
        if not integer or span >= 2:
            assert len(t) >= 2, (lo, hi, integer, t)
        if len(t) < 2:
            continue
        d = np.diff(t)
        ulps = 1e-13 * max(abs(t[0]), abs(t[-1]))       # the ticks' rounding, far from 0
        e = 10.0 ** math.floor(math.log10(d[0]) + 1e-9)
        mantissa = min(T.STEPS, key=lambda m: abs(d[0] / e - m))
        step = mantissa * e                              # the step exactly
        assert np.all(np.abs(d - step) <= 1e-9 * step + ulps), (t, step)
        assert all(abs(x - step * round(x / step)) <= 1e-9 * step + ulps for x in t)
        if integer:
            assert step >= 1 and step == round(step) and all(x == round(x) for x in t)
        for smaller in _smaller_steps(step, integer)[:1]:   # the finest step allowed
            assert span / smaller > 4 * (1 - 1e-9), (lo, hi, step, smaller)


@pytest.mark.parametrize("lo, hi, integer, ticks", [
    (0.0, 1.0, False, [0.0, 0.25, 0.5, 0.75, 1.0]),
    (0.0, 10.5, True, [0.0, 3.0, 6.0, 9.0]),
    (0.0, 4.2, True, [0.0, 2.0, 4.0]),             # a step of 1 would make 5 intervals
    (0.0, 63.0, True, [0.0, 20.0, 40.0, 60.0]),
    (-1.7, 1.6, False, [-1.0, 0.0, 1.0]),
    (2.6, 5.9, False, [3.0, 4.0, 5.0]),
    (3.3, 5.7, False, [3.6, 4.2, 4.8, 5.4]),       # a step of 0.6 (6 x 0.1)
    (0.0, 0.3, True, [0.0]),
])
def test_nice_ticks_by_hand(lo, hi, integer, ticks):
    assert T.nice_ticks(lo, hi, integer=integer) == pytest.approx(ticks)


@pytest.mark.parametrize("args, needle", [
    ((float("nan"), 1.0), "nice_ticks.lo = nan must be finite"),
    ((0.0, float("inf")), "nice_ticks.hi = inf must be finite"),
    ((1.0, 1.0), "nice_ticks.hi = 1.0 must be > lo = 1.0"),
    ((0.0, 1.0, 0), "nice_ticks.intervals = 0 must be an integer >= 1"),
    ((-1e308, 1e308), "must be in [1e-300, 1e300] to be ticked"),
    ((0.0, 5e-324), "must be in [1e-300, 1e300] to be ticked"),
    (("0", 1.0), "nice_ticks.lo = '0' must be a real number"),
])
def test_nice_ticks_rejects_bad_input(args, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        T.nice_ticks(*args)


def test_tick_labels_reject_a_non_finite_value():
    with pytest.raises(ValueError, match="tick_labels.values = inf must be finite"):
        T.tick_labels([float("inf"), 1.0])


@pytest.mark.parametrize("ticks, labels", [
    ([0.425, 0.45, 0.475, 0.5], ["0.425", "0.450", "0.475", "0.500"]),    # never 0.42
    ([2.8e-5, 2.88e-5, 2.96e-5], ["2.8e-5", "2.88e-5", "2.96e-5"]),        # no 1e-5 offset
    ([-1e-17, 0.5, 1.0], ["0.0", "0.5", "1.0"]),                           # float noise at 0
    ([50, 100, 150], ["50", "100", "150"]),
    ([1000.0, 1000.1, 1000.2], ["1000.0", "1000.1", "1000.2"]),
    ([42.0], ["42"]),
    ([], []),
])
def test_tick_labels_write_each_tick_exactly_with_the_fewest_digits(ticks, labels):
    assert T.tick_labels(ticks) == labels


def test_padded_widens_by_five_percent_and_a_single_value_by_five_percent_of_itself():
    assert T.padded(0.0, 10.0) == pytest.approx((-0.5, 10.5))
    assert T.padded(2.0, 2.0) == pytest.approx((1.9, 2.1))
    assert T.padded(0.0, 0.0) == pytest.approx((-0.5, 0.5))
    with pytest.raises(ValueError, match="padded.hi = 0.0 must be >= lo = 1.0"):
        T.padded(1.0, 0.0)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(nrows=0, ncols=1, figsize=(4, 3)), "Chart.nrows = 0 must be an integer >= 1"),
    (dict(nrows=1, ncols=1.5, figsize=(4, 3)), "Chart.ncols = 1.5 must be an integer >= 1"),
    (dict(nrows=1, ncols=1, figsize=(2, 3)), "Chart.figsize = (2, 3) must be > (2, 2) inches"),
    (dict(nrows=1, ncols=1, figsize=(4, float("nan"))), "Chart.figsize = nan must be finite"),
    (dict(nrows=1, ncols=9, figsize=(4, 3)), "leaves no room for 1 x 9 panels"),
    (dict(nrows=1, ncols=1, figsize=(4, 3), dpi=0), "Chart.dpi = 0.0 must be > 0"),
    (dict(nrows=2.0, ncols=1, figsize=(4, 3)), "Chart.nrows = 2.0 must be an integer >= 1"),
    (dict(nrows=True, ncols=1, figsize=(4, 3)), "Chart.nrows = True must be an integer >= 1"),
    (dict(nrows=1, ncols=1, figsize="43"), "Chart.figsize = '43' must be a pair of finite numbers"),
    (dict(nrows=1, ncols=1, figsize=(4, 3, 2)), "Chart.figsize = (4, 3, 2) must be a pair"),
    (dict(nrows=1, ncols=1, figsize=5), "Chart.figsize = 5 must be a pair of finite numbers"),
    (dict(nrows=2, ncols=1, figsize=(4, 3), hgap=-0.5), "Chart.hgap = -0.5 must be >= 0 inches"),
])
def test_a_chart_rejects_bad_input(kwargs, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        charts.Chart(**kwargs)


def test_a_legend_rejects_an_unknown_colour_or_key():
    chart = charts.Chart(1, 1, figsize=(4, 3))
    with pytest.raises(ValueError, match="Chart.legend.color = 'C9' must be one of C0, C1"):
        chart.legend([("FT", "C9", "patch")])
    with pytest.raises(ValueError, match="Chart.legend.kind = 'bar' must be one of patch, line"):
        chart.legend([("FT", "C0", "bar")])


def test_a_panel_rejects_bad_data():
    (ax,) = charts.Chart(1, 1, figsize=(4, 3)).panels
    with pytest.raises(RuntimeError, match="Panel.limits must be set"):
        ax.stairs([0, 1], [1], "C0")
    with pytest.raises(ValueError, match=re.escape("Panel.limits.xlim = (1, 1) must be increasing")):
        ax.limits((1, 1), (0, 1))
    with pytest.raises(ValueError, match=re.escape("Panel.limits.xlim = (0, 1, 2) must be a pair")):
        ax.limits((0, 1, 2), (0, 1))
    ax.limits((0, 1), (0, 1))
    bad = [(([0, 1], [1, 2], "C0"), "has 2 values and counts 2: edges must have one more"),
           (([0, 1], [1], "C7"), "Panel.stairs.color = 'C7' must be one of"),
           (([0, 1], [float("nan")], "C0"), "Panel.stairs.counts = nan must be finite"),
           (([0, float("inf")], [1], "C0"), "Panel.stairs.edges = inf must be finite"),
           (([1, 0], [1], "C0"), "Panel.stairs.edges = [1.0, 0.0] must be increasing"),
           (([0, 1], [-1], "C0"), "Panel.stairs.counts = [-1.0] must be >= 0")]
    for args, needle in bad:
        with pytest.raises(ValueError, match=re.escape(needle)):
            ax.stairs(*args)
    for alpha, needle in ((2, "Panel.stairs.alpha = 2.0 must be in [0, 1]"),
                          (float("nan"), "Panel.stairs.alpha = nan must be finite")):
        with pytest.raises(ValueError, match=re.escape(needle)):
            ax.stairs([0, 1], [1], "C0", alpha=alpha)
    with pytest.raises(ValueError, match="has 2 values and y 3: they must have as many"):
        ax.line([0, 1], [0, 1, 2], "C0")
    with pytest.raises(ValueError, match=re.escape("Panel.axes.xticks = [0, 2] has 2, not inside the limits")):
        ax.axes([0, 2], [])
    with pytest.raises(ValueError, match=re.escape("Panel.axes.yticks = [nan] has nan, not inside")):
        ax.axes([], [float("nan")])


def _geometry(figsize):
    """The single panel's frame in PNG pixels, from the margins (by hand), on whole pixels."""
    m, dpi = charts.FIXED_MARGINS, charts.DPI
    return tuple(round(v * dpi) for v in (m["left"], m["top"], figsize[0] - m["right"],
                                          figsize[1] - m["bottom"]))


def _chart(xlim, ylim, figsize=(4, 3)):
    chart = charts.Chart(1, 1, figsize=figsize)
    (ax,) = chart.panels
    ax.limits(xlim, ylim)
    return chart, ax


def test_a_histogram_fills_exactly_the_pixels_of_its_bars(tmp_path):
    """Limits that start away from 0 on both axes: the mapping's offsets are in play."""
    chart, ax = _chart((10.0, 14.0), (-2.0, 8.0))
    counts = (8, 5, 0, 2.5)
    ax.stairs([10.0, 11.0, 12.0, 13.0, 14.0], counts, "C0", alpha=1.0)
    img = Image.open(chart.save(tmp_path / "h.png")).convert("RGB")
    assert img.size == (440, 330)                          # 4 x 3 inches at 110 dpi
    left, top, right, bottom = _geometry((4, 3))
    y0 = bottom - 2 / 10 * (bottom - top)                 # the pixel row of count 0
    for i, n in enumerate(counts):
        x = int(left + (i + 0.5) / 4 * (right - left))     # the middle of bin i
        y_top = y0 - n / 10 * (bottom - top)
        assert img.getpixel((x, int(y0) + 3)) == WHITE     # nothing below count 0
        if n:
            assert img.getpixel((x, int(y0) - 3)) == charts.COLORS["C0"]
            assert img.getpixel((x, int(y_top) + 3)) == charts.COLORS["C0"]
        else:
            assert img.getpixel((x, int(y0) - 3)) == WHITE
        if y_top - 3 > top + 2:
            assert img.getpixel((x, int(y_top) - 3)) == WHITE


def test_data_outside_the_limits_are_cut_at_the_frame(tmp_path):
    chart, ax = _chart((0.0, 1.0), (0.0, 1.0))
    ax.stairs([-1.0, 0.5, 3.0], [5.0, 0.5], "C0", alpha=1.0)     # above and beside the frame
    ax.line([0.5, 0.5], [-4.0, 4.0], "C1")                       # through it, ends far out
    img = np.asarray(Image.open(chart.save(tmp_path / "c.png")).convert("RGB"))
    left, top, right, bottom = _geometry((4, 3))
    outside = np.ones(img.shape[:2], bool)
    outside[top:bottom, left:right] = False
    assert np.all(img[outside] == 255)                            # white outside the frame
    assert tuple(img[top + 3, left + 3]) == charts.COLORS["C0"]   # the bar fills up to the top
    assert tuple(img[top + 3, (left + right) // 2]) == charts.COLORS["C1"]   # the line reaches it


def test_the_frame_is_one_sharp_pixel_on_every_side(tmp_path):
    chart, ax = _chart((0.0, 1.0), (0.0, 1.0))
    ax.axes([], [])
    img = np.asarray(Image.open(chart.save(tmp_path / "f.png")).convert("L"))
    left, top, right, bottom = _geometry((4, 3))
    mid_x, mid_y = (left + right) // 2, (top + bottom) // 2
    for name, line, inside in (("left", img[mid_y, left], img[mid_y, left + 1]),
                               ("right", img[mid_y, right - 1], img[mid_y, right - 2]),
                               ("top", img[top, mid_x], img[top + 1, mid_x]),
                               ("bottom", img[bottom - 1, mid_x], img[bottom - 2, mid_x])):
        assert line == 0 and inside == 255, name


def test_two_histograms_blend_where_they_overlap(tmp_path):
    chart, ax = _chart((0.0, 2.0), (0.0, 1.0))
    ax.stairs([0.0, 2.0], [1.0], "C0", alpha=0.5)
    ax.stairs([1.0, 2.0], [1.0], "C1", alpha=0.5)
    img = Image.open(chart.save(tmp_path / "b.png")).convert("RGB")
    left, top, right, bottom = _geometry((4, 3))
    y = int((top + bottom) / 2)
    one = img.getpixel((int(left + 0.25 * (right - left)), y))
    both = img.getpixel((int(left + 0.75 * (right - left)), y))
    c0, c1 = np.array(charts.COLORS["C0"]), np.array(charts.COLORS["C1"])
    expect_one = 0.5 * c0 + 0.5 * 255                       # C0 over white
    expect_both = 0.5 * c1 + 0.5 * expect_one               # then C1 over that
    assert np.allclose(one, expect_one, atol=2) and np.allclose(both, expect_both, atol=2)


def test_a_line_breaks_at_a_missing_value(tmp_path):
    chart, ax = _chart((0.0, 3.0), (-1.0, 1.0))
    ax.line([0.0, 1.0, 2.0, 3.0], [0.0, 0.0, float("nan"), 0.0], "C1")
    img = Image.open(chart.save(tmp_path / "l.png")).convert("RGB")
    left, top, right, bottom = _geometry((4, 3))
    y = (top + bottom) // 2

    def at(x):
        return img.getpixel((int(left + x / 3 * (right - left)), y))
    assert at(0.5) == charts.COLORS["C1"]                   # the segment 0 -> 1
    assert at(1.5) == WHITE and at(2.5) == WHITE            # none across the gap
    assert at(3.0 - 0.02) == charts.COLORS["C1"]            # the last point's marker


def _dark(img, box):
    x0, y0, x1, y1 = (int(v) for v in box)
    return np.asarray(img.crop((x0, y0, x1 + 1, y1 + 1)).convert("L")) < 128


def test_labels_and_ticks_are_kept_where_they_were_drawn(tmp_path):
    chart = charts.Chart(1, 2, figsize=(8, 3))
    for ax in chart.panels:
        ax.limits((0.0, 1.0), (0.0, 1.0))
        ax.axes([0, 0.5, 1], [0, 1], "x (s)", "y (m)")
    chart.legend([("FT", "C0", "patch"), ("PD", "C1", "line")])
    img = Image.open(chart.save(tmp_path / "t.png")).convert("RGB")
    kinds = [b["kind"] for b in chart.boxes]
    assert kinds.count("panel") == 2 and kinds.count("tick") == 10 and kinds.count("legend") == 1
    labels = [b for b in chart.boxes if b["kind"] in ("xlabel", "ylabel")]
    assert [b["text"] for b in labels] == ["x (s)", "y (m)"] * 2
    assert [b["text"] for b in chart.boxes if b["kind"] == "tick"][:5] == ["0.0", "0.5", "1.0", "0", "1"]
    for b in chart.boxes:
        if b["kind"] != "panel":
            assert _dark(img, b["box"]).any(), b            # the text (or key) is there
    frames = {b["panel"]: b["box"] for b in chart.boxes if b["kind"] == "panel"}
    for b in chart.boxes:                                  # ticks below / left of the frame
        if b["kind"] in ("tick", "xlabel"):
            f = frames[b["panel"]]
            below, left_of = b["box"][1] >= f[3], b["box"][2] <= f[0]
            assert below or left_of, b
        if b["kind"] == "ylabel":
            assert b["box"][2] <= frames[b["panel"]][0]


def test_the_y_label_reads_from_bottom_to_top(tmp_path):
    """Its pixels equal the horizontal rendering of the same text turned a quarter left
    (counter-clockwise), made here with Pillow directly."""
    from PIL import ImageDraw
    chart, ax = _chart((0.0, 1.0), (0.0, 1.0))
    ax.axes([], [], "", "W.")
    img = Image.open(chart.save(tmp_path / "y.png")).convert("L")
    (b,) = [b for b in chart.boxes if b["kind"] == "ylabel"]
    got = _dark(img, b["box"])
    f = charts._font(chart._px(charts.POINTS["font"]))
    x0, y0, x1, y1 = ImageDraw.Draw(Image.new("L", (1, 1))).textbbox((0, 0), "W.", font=f, anchor="lt")
    flat = Image.new("L", (int(x1 - x0) + 2, int(y1 - y0) + 2), 0)
    ImageDraw.Draw(flat).text((1 - x0, 1 - y0), "W.", font=f, fill=255, anchor="lt")
    turned = flat.rotate(90, expand=True)
    turned = turned.reduce(charts.SUPERSAMPLE) if charts.SUPERSAMPLE > 1 else turned
    want = np.asarray(turned) >= 128
    # the same shape, not its mirror: compare the ink's centre of mass, top vs bottom half
    def tops(a):
        rows = np.nonzero(a.any(axis=1))[0]
        a = a[rows[0]:rows[-1] + 1]
        h = a.shape[0] // 2
        return a[:h].sum() - a[-h:].sum()
    assert np.sign(tops(got)) == np.sign(tops(want)) != 0
    upside_down = np.asarray(flat.rotate(-90, expand=True).reduce(charts.SUPERSAMPLE)) >= 128
    assert np.sign(tops(upside_down)) == -np.sign(tops(want))   # the test tells them apart


def test_the_font_is_matplotlibs_dejavu_sans():
    path = charts._font_file()
    assert path is not None and path.endswith("DejaVuSans.ttf")
    assert charts._font(15).getname()[0] == "DejaVu Sans"
