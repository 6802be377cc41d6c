"""quadsym.background.Background: one call in a forked child, its value, its errors, its end."""
import os
import time

import numpy as np
import pytest

from quadsym.background import Background, BackgroundError


def test_the_value_comes_back_from_a_real_child():
    big = np.arange(300_000, dtype=float)            # shared by the fork, larger than a pipe buffer back
    with Background(lambda: (os.getpid(), big * 2), "doubling") as bg:
        assert bg.pid is not None and bg.pid != os.getpid()
        pid, value = bg.result()
    assert pid != os.getpid() and np.array_equal(value, big * 2)
    assert bg.result()[0] == pid                       # collected once, kept


def test_an_error_in_the_child_is_raised_with_its_traceback():
    def bad():
        raise ValueError("gains = -1 must be > 0")
    with Background(bad, "the scan") as bg:
        with pytest.raises(BackgroundError, match="the scan in the background failed") as info:
            bg.result()
    assert "ValueError: gains = -1 must be > 0" in str(info.value)


def test_leaving_the_block_early_ends_the_child():
    with pytest.raises(KeyboardInterrupt):
        with Background(lambda: time.sleep(30), "sleeping") as bg:
            pid = bg.pid
            raise KeyboardInterrupt
    with pytest.raises(ProcessLookupError):
        os.kill(pid, 0)
