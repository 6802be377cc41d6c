"""quadsym.charts: round ticks, limits, and PNGs whose pixels are where the data say.

Oracles: properties of round ticks checked over 20,000 random ranges, hand-computed
values, and the pixels of the written PNG against the panel geometry computed here by hand.
"""
import math

import numpy as np
import pytest
from PIL import Image

from quadsym import charts

WHITE = (255, 255, 255)


def test_nice_ticks_are_round_evenly_spaced_and_inside_the_range():
    rng = np.random.default_rng(1)
    for _ in range(20_000):
        lo = rng.uniform(-100, 100) * 10.0 ** rng.integers(-6, 6)
        hi = lo + rng.uniform(0.01, 100) * 10.0 ** rng.integers(-6, 6)
        integer = bool(rng.integers(2))
        t = charts.nice_ticks(lo, hi, integer=integer)
        span = hi - lo
        assert len(t) <= 5 and all(lo - 1e-9 * span <= x <= hi + 1e-9 * span for x in t)
        if not integer or span >= 2:
            assert len(t) >= 2, (lo, hi, integer, t)
        if len(t) > 1:
            d = np.diff(t)
            ulps = 1e-13 * max(abs(t[0]), abs(t[-1]))       # the ticks' rounding, far from 0
            e = 10.0 ** math.floor(math.log10(d[0]) + 1e-9)
            mantissa = min((1, 2, 2.5, 4, 5, 10), key=lambda s: abs(d[0] / e - s))
            step = mantissa * e                                 # the step exactly
            assert np.all(np.abs(d - step) <= 1e-9 * step + ulps), (t, step)
            assert all(abs(x - step * round(x / step)) <= 1e-9 * step + ulps for x in t)
        if integer:
            assert all(x == round(x) for x in t)
            assert len(t) < 2 or (np.diff(t)[0] / 10 ** math.floor(math.log10(np.diff(t)[0]) + 1e-9)
                                  in (1, 2, 4, 5))


@pytest.mark.parametrize("lo, hi, integer, ticks", [
    (0.0, 1.0, False, [0.0, 0.25, 0.5, 0.75, 1.0]),
    (0.0, 10.5, True, [0.0, 4.0, 8.0]),
    (0.0, 4.2, True, [0.0, 2.0, 4.0]),             # a step of 1 would make 5 intervals
    (0.0, 63.0, True, [0.0, 20.0, 40.0, 60.0]),
    (-1.7, 1.6, False, [-1.0, 0.0, 1.0]),
    (2.6, 5.9, False, [3.0, 4.0, 5.0]),
    (0.0, 0.3, True, [0.0]),
])
def test_nice_ticks_by_hand(lo, hi, integer, ticks):
    assert charts.nice_ticks(lo, hi, integer=integer) == pytest.approx(ticks)


@pytest.mark.parametrize("args, needle", [
    ((float("nan"), 1.0), "lo = nan must be a finite number"),
    ((0.0, float("inf")), "hi = inf must be a finite number"),
    ((1.0, 1.0), "must have lo < hi"),
    ((0.0, 1.0, 0), "intervals = 0 must be an integer >= 1"),
])
def test_nice_ticks_rejects_bad_input(args, needle):
    with pytest.raises(ValueError, match=needle.replace("(", r"\(")):
        charts.nice_ticks(*args)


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
    assert charts.tick_labels(ticks) == labels


def test_padded_widens_by_five_percent_and_a_single_value_by_five_percent_of_itself():
    assert charts.padded(0.0, 10.0) == pytest.approx((-0.5, 10.5))
    assert charts.padded(2.0, 2.0) == pytest.approx((1.9, 2.1))
    assert charts.padded(0.0, 0.0) == pytest.approx((-0.5, 0.5))
    with pytest.raises(ValueError, match="must have lo <= hi"):
        charts.padded(1.0, 0.0)


@pytest.mark.parametrize("kwargs, needle", [
    (dict(nrows=0, ncols=1, figsize=(4, 3)), "nrows = 0 must be an integer >= 1"),
    (dict(nrows=1, ncols=1.5, figsize=(4, 3)), "ncols = 1.5 must be an integer >= 1"),
    (dict(nrows=1, ncols=1, figsize=(2, 3)), "figsize = (2, 3) must be > (2, 2) inches"),
    (dict(nrows=1, ncols=1, figsize=(4, float("nan"))), "figsize = nan must be a finite number"),
    (dict(nrows=1, ncols=9, figsize=(4, 3)), "leaves no room for 1 x 9 panels"),
    (dict(nrows=1, ncols=1, figsize=(4, 3), dpi=0), "dpi = 0.0 must be > 0"),
])
def test_a_chart_rejects_bad_input(kwargs, needle):
    with pytest.raises(ValueError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        charts.Chart(**kwargs)


def test_a_panel_rejects_bad_data():
    (ax,) = charts.Chart(1, 1, figsize=(4, 3)).panels
    with pytest.raises(RuntimeError, match="Panel.limits must be set"):
        ax.stairs([0, 1], [1], "C0")
    with pytest.raises(ValueError, match=r"xlim = \(1.0, 1.0\) must be increasing"):
        ax.limits((1, 1), (0, 1))
    ax.limits((0, 1), (0, 1))
    with pytest.raises(ValueError, match="edges has 2 values, counts 2: edges must have one more"):
        ax.stairs([0, 1], [1, 2], "C0")


def _geometry(figsize):
    """The single panel's frame in PNG pixels, from the margins (by hand)."""
    m, dpi = charts.FIXED_MARGINS, charts.DPI
    return (m["left"] * dpi, m["top"] * dpi, (figsize[0] - m["right"]) * dpi,
            (figsize[1] - m["bottom"]) * dpi)


def test_a_histogram_fills_exactly_the_pixels_of_its_bars(tmp_path):
    chart = charts.Chart(1, 1, figsize=(4, 3))
    (ax,) = chart.panels
    ax.limits((0.0, 4.0), (0.0, 10.0))
    counts = (10, 5, 0, 2.5)
    ax.stairs([0.0, 1.0, 2.0, 3.0, 4.0], counts, "C0", alpha=1.0)
    img = Image.open(chart.save(tmp_path / "h.png")).convert("RGB")
    assert img.size == (440, 330)                          # 4 x 3 inches at 110 dpi
    left, top, right, bottom = _geometry((4, 3))
    for i, n in enumerate(counts):
        x = int(left + (i + 0.5) / 4 * (right - left))     # the middle of bin i
        y_top = bottom - n / 10 * (bottom - top)
        if n:
            assert img.getpixel((x, int(bottom) - 3)) == charts.COLORS["C0"]
            assert img.getpixel((x, int(y_top) + 3)) == charts.COLORS["C0"]
        else:
            assert img.getpixel((x, int(bottom) - 3)) == WHITE
        if y_top - 3 > top + 2:
            assert img.getpixel((x, int(y_top) - 3)) == WHITE


def test_two_histograms_blend_where_they_overlap(tmp_path):
    chart = charts.Chart(1, 1, figsize=(4, 3))
    (ax,) = chart.panels
    ax.limits((0.0, 2.0), (0.0, 1.0))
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
    chart = charts.Chart(1, 1, figsize=(4, 3))
    (ax,) = chart.panels
    ax.limits((0.0, 3.0), (-1.0, 1.0))
    ax.line([0.0, 1.0, 2.0, 3.0], [0.0, 0.0, float("nan"), 0.0], "C1")
    img = Image.open(chart.save(tmp_path / "l.png")).convert("RGB")
    left, top, right, bottom = _geometry((4, 3))
    y = int(round((top + bottom) / 2))

    def at(x):
        return img.getpixel((int(left + x / 3 * (right - left)), y))
    assert at(0.5) == charts.COLORS["C1"]                   # the segment 0 -> 1
    assert at(1.5) == WHITE and at(2.5) == WHITE            # none across the gap
    assert at(3.0 - 0.02) == charts.COLORS["C1"]            # the last point's marker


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
    for b in labels:
        x0, y0, x1, y1 = (int(v) for v in b["box"])
        inside = np.asarray(img.crop((x0, y0, x1 + 1, y1 + 1)))
        assert inside.min() < 100                         # dark text pixels are there
        if b["kind"] == "ylabel":
            assert y1 - y0 > x1 - x0                      # turned a quarter
    assert [b["text"] for b in chart.boxes if b["kind"] == "tick"][:5] == ["0.0", "0.5", "1.0", "0", "1"]


def test_the_font_is_matplotlibs_dejavu_sans():
    path = charts._font_file()
    assert path is not None and path.endswith("DejaVuSans.ttf")
    assert charts._font(15).getname()[0] == "DejaVu Sans"
