"""The flight animation draws the simulated attitude (quadsym.animation)."""
import numpy as np
import pytest

import quadsym
from quadsym.animation import ROTOR_BODY, FlightAnimation

from numpy_reference import qmul


def _rotate(q, v):
    """q (x) (0, v) (x) conj(q): the independent oracle of R(q) v (numpy_reference.qmul)."""
    qc = q * np.array([1, -1, -1, -1])
    return qmul(qmul(q, np.r_[0.0, v]), qc)[1:]


@pytest.fixture(scope="module")
def anim():
    trs = {"FT": quadsym.simulate("ft", duration=4.0), "PD": quadsym.simulate("pd", duration=4.0)}
    return FlightAnimation(trs, stride=400), trs


def test_drawn_body_axes_and_rotors_are_R_of_the_simulated_quaternion(anim):
    a, trs = anim
    for frame in (0, 3, len(a.frames) - 1):
        k = a.frames[frame]
        for (axes, rotors), tr in zip(a.draw(frame), trs.values()):
            p, q = tr.p[k], tr.q[k]
            for i in range(3):
                e = np.eye(3)[i]
                assert np.allclose(axes[i, 0], p, atol=1e-15)
                assert np.allclose(axes[i, 1] - p, a.arm * _rotate(q, e), atol=1e-12)
            for j in range(4):
                assert np.allclose(rotors[j] - p, a.arm * _rotate(q, ROTOR_BODY[j]), atol=1e-12)
    # the drawing shows altitude -z: the artist holds -z of the body axes' tips
    (axes, _), = a.draw(2)[:1]
    line = a.artists[0]["body"][2]
    assert np.allclose(line.get_data_3d()[2], -axes[2][:, 2])


@pytest.mark.slow
def test_gif_is_written_and_other_suffixes_are_refused(anim, tmp_path):
    a, _ = anim
    with pytest.raises(ValueError, match="must end in .gif or .mp4"):
        a.save(tmp_path / "x.avi")
    out = a.save(tmp_path / "flight.gif")
    from PIL import Image
    im = Image.open(out)
    assert im.n_frames == len(a.frames)


def test_the_gif_rendered_in_two_processes_is_the_one_process_gif(tmp_path, monkeypatch):
    """The frames of flight.gif are rendered half in a forked child (2 CPUs): the file is
    byte for byte the one a single process writes (and it no longer takes 231 s but 77 s
    in `quadsym reproduce --animation` on the 2-core machine)."""
    import os
    import quadsym
    from quadsym.animation import FlightAnimation
    trs = {c.upper(): quadsym.simulate(controller=c, duration=3.0) for c in ("ft", "pd")}
    FlightAnimation(trs, stride=100).save(tmp_path / "two.gif")
    monkeypatch.setattr(os, "cpu_count", lambda: 1)
    FlightAnimation(trs, stride=100).save(tmp_path / "one.gif")
    assert (tmp_path / "two.gif").read_bytes() == (tmp_path / "one.gif").read_bytes()
