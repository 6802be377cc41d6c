"""report.BackgroundFigures: figures drawn in a forked child, errors and early exits handled."""
import os
import time

import pytest

from quadsym.interrupts import leftover_processes
from quadsym.report import BackgroundFigures, figure, save_figure


def _others():
    """This process's other children (an earlier test in this worker may have left some)."""
    return set(leftover_processes())


def _draw(path):
    fig, ax = figure()
    ax.plot([0, 1, 2], [1, 0, 1])
    save_figure(fig, path)


def test_the_child_draws_every_figure_and_the_parent_goes_on(tmp_path):
    before = _others()
    paths = [tmp_path / f"f{i}.png" for i in range(3)]
    with BackgroundFigures([lambda p=p: _draw(p) for p in paths]) as bg:
        assert bg.pid is not None and bg.pid != os.getpid()   # a real child process
        parent = tmp_path / "parent.png"
        _draw(parent)
    for p in paths + [parent]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert _others() <= before


def test_a_failing_task_raises_with_the_childs_traceback(tmp_path):
    def bad():
        raise ValueError("no such column 'zz'")
    before = _others()
    with pytest.raises(RuntimeError, match=r"(?s)drawing figures in the background failed:.*"
                                           r"ValueError: no such column 'zz'"):
        with BackgroundFigures([lambda: _draw(tmp_path / "a.png"), bad]):
            pass
    assert (tmp_path / "a.png").exists() and _others() <= before


def test_leaving_the_block_early_ends_the_child(tmp_path):
    marker = tmp_path / "late.png"

    def slow():
        time.sleep(30)
        _draw(marker)
    before = _others()
    t0 = time.monotonic()
    with pytest.raises(KeyError):
        with BackgroundFigures([slow]):
            raise KeyError("the caller failed")
    assert time.monotonic() - t0 < 5 and _others() <= before and not marker.exists()
