"""The campaign's figures (quadsym.campaign.report): what they show (figure_data) and a
layout in which every axis label can be read (the drawing itself: tests/test_charts.py)."""
import numpy as np
import pytest

from quadsym.campaign import report as R
from quadsym.campaign.runner import CampaignResult
from quadsym.campaign.spec import CampaignSpec

#: draw columns (KNOB_AXES) of the knobs the tests spread, and their nominal values
NOMINAL = {"m": 0.48, "tilt0_deg": 30.0, "b": 2.9e-5, "loe": 0.1, "noise_pos": 1e-3}
KNOBS = {"mass": 0.1, "attitude": 30, "b": 0.05, "loe": 0.2, "noise_pos": 0.002}


def _result(n, knobs, seed=0):
    """A made-up result of ``n`` draws (outcomes as the figures read them)."""
    rng = np.random.default_rng(seed)
    draws = {k: v * (1 + 0.1 * rng.uniform(-1, 1, n)) for k, v in NOMINAL.items()}
    table = {}
    for c in ("ft", "pd"):
        t_conv = rng.uniform(2, 4, n)
        t_conv[rng.uniform(size=n) < 0.3] = np.nan          # not converged
        table[c] = {"t_conv": t_conv, "res_norm": 10.0 ** rng.uniform(-5, 0, n),
                    "peak_tilt_deg": rng.uniform(20, 60, n), "sat_frac": rng.uniform(0, 0.1, n),
                    "converged": np.isfinite(t_conv)}
    return CampaignResult(CampaignSpec(n=n, knobs=knobs), draws, table, 0.0, "made up")


def test_one_value_gets_histogram_bins_of_a_readable_width():
    """One draw flown the same by both controllers (every value equal): bins of +-5 %
    around it, not 1e-12 wide (whose tick labels would be an offset text)."""
    res = _result(1, {"mass": 0.1})
    res.table["pd"] = res.table["ft"] = {"t_conv": np.array([2.5]), "res_norm": np.array([1e-3]),
                                         "peak_tilt_deg": np.array([42.2]),
                                         "sat_frac": np.array([0.0]), "converged": np.array([True])}
    data = R.figure_data(res)
    for (lab, (bins, counts)), width in zip(data["histograms"], (0.25, 0.3, 4.22, 0.1)):
        assert bins[-1] - bins[0] == pytest.approx(width), lab
        assert all(int(n.sum()) == 1 for n in counts.values()), lab


def test_figure_data_holds_what_the_figures_show():
    res = _result(200, KNOBS)
    data = R.figure_data(res)
    assert [lab for lab, _ in data["histograms"]] == [lab for _, lab in R.HISTOGRAMS]
    (_, (_, counts)), = data["histograms"][:1]
    for c, t in res.table.items():        # every finite convergence time is counted once
        assert counts[c].sum() == np.isfinite(t["t_conv"]).sum()
    assert [lab for lab, _, _ in data["knobs"]] == [f"{k}: {R.KNOB_AXES[k][1]}" for k in sorted(KNOBS)]
    for _, mids, rates in data["knobs"]:
        assert np.all(np.diff(mids) > 0)
        for rate in rates.values():
            assert rate.shape == mids.shape and np.all((rate >= 0) & (rate <= 1))


def _overlap(a, b):
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def test_every_axis_label_is_clear_of_the_other_panels(tmp_path, monkeypatch):
    """Five knobs: two rows of panels; every tick label, axis label and the legend lies
    inside the PNG, outside every panel's frame and clear of every other text."""
    from PIL import Image
    charts = []

    class Kept(R.Chart):
        def save(self, path):
            charts.append(self)
            return super().save(path)
    monkeypatch.setattr(R, "Chart", Kept)
    assert R.plot(tmp_path, _result(64, KNOBS)) == ["histograms.png", "success_vs_knobs.png"]
    sizes = {"histograms.png": (1760, 396), "success_vs_knobs.png": (1760, 704)}   # inches x 110 dpi
    for name, size in sizes.items():
        assert Image.open(tmp_path / name).size == size
    assert len(charts) == 2
    for chart, drawn in zip(charts, (4, 5)):         # 4 histograms; 5 knobs of a 2 x 4 grid
        w, h = chart.size
        frames = {b["panel"]: b["box"] for b in chart.boxes if b["kind"] == "panel"}
        assert sorted(frames) == list(range(drawn))
        texts = [b for b in chart.boxes if b["kind"] != "panel"]
        assert {"tick", "xlabel", "ylabel", "legend"} <= {b["kind"] for b in texts}
        for b in texts:
            x0, y0, x1, y1 = b["box"]
            assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h, b
            for i, frame in frames.items():         # outside every frame, its own included
                if b["kind"] != "note":
                    assert not _overlap(b["box"], frame), (b, i)
        for i, b in enumerate(texts):               # and clear of one another
            for other in texts[i + 1:]:
                assert not _overlap(b["box"], other["box"]), (b, other)
