"""A flight animation of section 4: FT and PD side by side, in 3D, from the simulated q.

Each panel draws the vehicle at time t_k: its body axes (b_x red, b_y green, b_z blue,
``arm`` long), its four rotors at the arm positions of eq. (10) (rotor 1 at +b_x, 2 at
-b_y, 3 at -b_x, 4 at +b_y, so that tau_1 = d b (w_2^2 - w_4^2) and
tau_2 = d b (w_1^2 - w_3^2)), the path flown so far and the set-points of (53).  The body
axes are the columns of R(q_k) (:func:`quadsym.quaternion.rotation_matrix`, the plant's own
rotation), so the drawn attitude is the simulated quaternion's.  Axes are NED (z down):
the plot's vertical axis is altitude -z.  Written as GIF (Pillow) or MP4 (ffmpeg, if
installed) by matplotlib's animation writers.
"""
from functools import lru_cache

import casadi as ca
import numpy as np

from . import quaternion as quat
from .validation import ParameterError

#: Rotor positions in body axes, as multiples of the arm length d (eq. 10's geometry).
ROTOR_BODY = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


@lru_cache(maxsize=None)
def _rotation_function():
    q = ca.SX.sym("q", 4)
    return ca.Function("R", [q], [quat.rotation_matrix(q)]).map(1)


def rotation_matrices(q):
    """R(q) (body -> inertial) of (N, 4) quaternions as (N, 3, 3), from the CasADi builder.

    Parameters
    ----------
    q : array_like
        (N, 4) or (4,) unit quaternions, scalar first.

    Returns
    -------
    numpy.ndarray
        (N, 3, 3) rotation matrices R(q).
    """
    q = np.atleast_2d(np.asarray(q, float))
    f = _rotation_function()
    return np.array([np.array(f(qk)) for qk in q])


def _to_plot(v):
    """NED (x, y, z) -> plot (x, y, altitude = -z)."""
    v = np.asarray(v, float)
    return np.stack([v[..., 0], v[..., 1], -v[..., 2]], axis=-1)


def frame_geometry(p, q, arm):
    """Segments drawn for one sample: body axes (3 x [start, end]) and rotor centres (4 x 3),
    in NED.

    Parameters
    ----------
    p : numpy.ndarray
        (3,) position in NED, m.
    q : numpy.ndarray
        (4,) attitude quaternion, scalar first.
    arm : float
        Drawn arm length, m.

    Returns
    -------
    axes : numpy.ndarray
        (3, 2, 3) start and end points of the body axes b_x, b_y, b_z, NED, m.
    rotors : numpy.ndarray
        (4, 3) rotor centres, NED, m.
    """
    R = rotation_matrices(q)[0]
    axes = np.array([[p, p + arm * R[:, i]] for i in range(3)])
    rotors = p + arm * ROTOR_BODY @ R.T
    return axes, rotors


class FlightAnimation:
    """The animation of several trajectories (one panel each) on a common time grid.

    Parameters
    ----------
    trajectories : dict
        Panel title -> :class:`quadsym.simulation.Trajectory` (same controller rate).
    arm : float
        Drawn arm length (m); the real d = 0.225 m is invisible on a 3 m flight, so the
        default draws the vehicle 3x enlarged (and says so in the title).
    fps, stride : int
        Frames per second of the file, and samples between frames.
    """

    def __init__(self, trajectories, arm=0.675, fps=20, stride=100):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        if not trajectories:
            raise ParameterError("trajectories = {} must name at least one run")
        if not (isinstance(stride, int) and stride >= 1):
            raise ParameterError(f"stride = {stride!r} must be an integer >= 1")
        self.trs = dict(trajectories)
        self.arm, self.fps, self.stride = float(arm), int(fps), stride
        n = min(tr.t.size for tr in self.trs.values())
        self.frames = np.arange(0, n, stride)
        self.fig = plt.figure(figsize=(5.2 * len(self.trs), 5.0), layout="constrained")
        self.artists = []
        allp = np.concatenate([_to_plot(tr.p) for tr in self.trs.values()])
        refs = np.concatenate([_to_plot(tr.ref) for tr in self.trs.values()])
        lo = np.minimum(allp.min(0), refs.min(0)) - self.arm
        hi = np.maximum(allp.max(0), refs.max(0)) + self.arm
        for i, (title, tr) in enumerate(self.trs.items()):
            ax = self.fig.add_subplot(1, len(self.trs), i + 1, projection="3d")
            ax.set_xlim(lo[0], hi[0]); ax.set_ylim(lo[1], hi[1]); ax.set_zlim(lo[2], hi[2])
            ax.set_xlabel("x (m, north)"); ax.set_ylabel("y (m, east)"); ax.set_zlabel("altitude -z (m)")
            # a 3D box fills its panel to the edge: shrink it so the z label is not cut off
            ax.set_box_aspect(None, zoom=0.85)
            sp = np.unique(_to_plot(tr.ref), axis=0)
            ax.scatter(sp[:, 0], sp[:, 1], sp[:, 2], marker="x", color="k", label="set-points (53)")
            path, = ax.plot([], [], [], color="0.5", lw=1, label="path")
            body = [ax.plot([], [], [], color=c, lw=2)[0] for c in ("C3", "C2", "C0")]
            arms = [ax.plot([], [], [], color="k", lw=1)[0] for _ in range(2)]
            rotors = ax.scatter([], [], [], s=30, color="C1", depthshade=False)
            text = ax.text2D(0.02, 0.95, "", transform=ax.transAxes)
            ax.set_title(f"{title}  (vehicle drawn {self.arm / 0.225:.0f}x)")
            ax.legend(loc="lower right", fontsize=7)
            self.artists.append(dict(tr=tr, path=path, body=body, arms=arms, rotors=rotors, text=text))

    def draw(self, frame):
        """Draw frame ``frame`` (index into :attr:`frames`); returns the drawn segments per
        panel: ``[(body_axes (3, 2, 3) NED, rotors (4, 3) NED)]`` for the tests.

        Parameters
        ----------
        frame : int
            Index into :attr:`frames`.

        Returns
        -------
        list of tuple
            Per panel, ``(body_axes, rotors)`` in NED, m.
        """
        k = int(self.frames[frame])
        drawn = []
        for a in self.artists:
            tr = a["tr"]
            axes, rot = frame_geometry(tr.p[k], tr.q[k], self.arm)
            P = _to_plot(tr.p[:k + 1])
            a["path"].set_data_3d(P[:, 0], P[:, 1], P[:, 2])
            for line, seg in zip(a["body"], _to_plot(axes)):
                line.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
            R = _to_plot(rot)
            for line, (i, j) in zip(a["arms"], ((0, 2), (1, 3))):
                line.set_data_3d(R[[i, j], 0], R[[i, j], 1], R[[i, j], 2])
            a["rotors"]._offsets3d = (R[:, 0], R[:, 1], R[:, 2])
            a["text"].set_text(f"t = {tr.t[k]:5.2f} s")
            drawn.append((axes, rot))
        return drawn

    def save(self, path):
        """Write the animation to ``path`` (.gif with Pillow, .mp4 with ffmpeg).

        Parameters
        ----------
        path : str or pathlib.Path
            Output file, ending in ``.gif`` or ``.mp4``.

        Returns
        -------
        str
            ``path``.

        Raises
        ------
        ValueError
            For another suffix, or ``.mp4`` without ffmpeg.
        """
        import shutil
        path = str(path)
        if path.endswith(".mp4"):
            if shutil.which("ffmpeg") is None:
                raise ParameterError(f"path = {path!r}: MP4 needs ffmpeg, which is not installed; "
                                 "write a .gif")
        elif not path.endswith(".gif"):
            raise ParameterError(f"path = {path!r} must end in .gif or .mp4")
        # the panels' limits are fixed, so the constrained layout of the first frame holds
        # for all: solved once, then frozen (half the time of the GIF's 400 frames)
        self.draw(0)
        self.fig.canvas.draw()
        self.fig.set_layout_engine("none")
        if path.endswith(".mp4"):
            import matplotlib.animation as anim
            ani = anim.FuncAnimation(self.fig, self.draw, frames=len(self.frames), blit=False)
            ani.save(path, writer=anim.FFMpegWriter(fps=self.fps))
        else:
            self._save_gif(path)
        import matplotlib.pyplot as plt
        plt.close(self.fig)
        return path

    def _rgba(self, frame):
        """Frame ``frame`` drawn and rendered: raw RGBA bytes, as matplotlib's PillowWriter
        grabs them (savefig, format rgba, the figure's dpi)."""
        import io
        self.draw(frame)
        buf = io.BytesIO()
        self.fig.savefig(buf, format="rgba", dpi=self.fig.dpi)
        return buf.getvalue()

    def _save_gif(self, path):
        """The GIF, its frames rendered in two processes where fork and two CPUs exist (the
        second half in a forked child, sent back raw through a pipe), then written as
        matplotlib's PillowWriter writes it: the same bytes as one process would give."""
        import os
        import threading
        from PIL import Image
        n = len(self.frames)
        w, h = (int(round(v)) for v in self.fig.get_size_inches() * self.fig.dpi)
        size = w * h * 4
        raw = [None] * n
        if n >= 2 and hasattr(os, "fork") and (os.cpu_count() or 1) > 1:
            mid = n // 2
            r, wfd = os.pipe()
            parent = os.getpid()
            pid = os.fork()
            if pid == 0:                                   # the child: frames mid .. n-1
                code = 1
                try:
                    os.close(r)
                    from .interrupts import die_with_parent
                    die_with_parent(parent)
                    with os.fdopen(wfd, "wb") as fh:
                        for k in range(mid, n):
                            fh.write(self._rgba(k))
                    code = 0
                finally:
                    os._exit(code)
            os.close(wfd)
            got = []

            def read():                                    # drain the pipe meanwhile
                with os.fdopen(r, "rb") as fh:
                    for _ in range(mid, n):
                        chunk = fh.read(size)
                        if len(chunk) != size:
                            return
                        got.append(chunk)
            reader = threading.Thread(target=read, daemon=True)
            reader.start()
            try:
                for k in range(mid):
                    raw[k] = self._rgba(k)
                reader.join()
                _, status = os.waitpid(pid, 0)
                pid = None
            finally:
                if pid is not None:                        # an error or Ctrl-C: end the child
                    import signal
                    try:
                        os.kill(pid, signal.SIGKILL)
                        os.waitpid(pid, 0)
                    except (ProcessLookupError, ChildProcessError):
                        pass
            if status != 0 or len(got) != n - mid:
                raise RuntimeError(f"rendering the GIF's frames in a child process failed "
                                   f"(wait status {status}, {len(got)}/{n - mid} frames)")
            raw[mid:] = got
        else:
            for k in range(n):
                raw[k] = self._rgba(k)
        frames = []
        for data in raw:
            im = Image.frombuffer("RGBA", (w, h), data, "raw", "RGBA", 0, 1)
            frames.append(im if im.getextrema()[3][0] < 255 else im.convert("RGB"))
        frames[0].save(path, save_all=True, append_images=frames[1:],
                       duration=int(1000 / self.fps), loop=0)
