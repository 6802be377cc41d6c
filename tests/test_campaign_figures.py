"""The campaign's figures (quadsym.campaign.report): what they show (figure_data), tick
labels that need no offset text, and a layout in which every axis label can be read."""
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
    assert R.tick_labels(ticks) == labels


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


def test_every_axis_label_is_clear_of_the_other_panels(tmp_path, monkeypatch):
    """Five knobs: two rows of panels; no axis label (nor offset text) is hidden under
    another panel, and no tick label carries an offset or multiplier."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    figs, save = [], R.save_figure

    def keep(fig, path):
        figs.append(fig)
        return save(fig, path)
    monkeypatch.setattr(R, "save_figure", keep)
    assert R.plot(tmp_path, _result(64, KNOBS)) == ["histograms.png", "success_vs_knobs.png"]
    assert all((tmp_path / name).stat().st_size > 0 for name in ("histograms.png", "success_vs_knobs.png"))
    for fig in figs:
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        renderer = canvas.get_renderer()
        panels = [ax for ax in fig.axes if ax.axison]
        for ax in panels:
            assert ax.xaxis.get_offset_text().get_text() == ""
            for label in (ax.xaxis.label, ax.yaxis.label):
                if not label.get_text():
                    continue
                box = label.get_window_extent(renderer)
                assert fig.bbox.contains(box.x0, box.y0) and fig.bbox.contains(box.x1, box.y1)
                for other in panels:
                    if other is not ax:
                        assert not box.overlaps(other.get_window_extent(renderer)), label.get_text()
