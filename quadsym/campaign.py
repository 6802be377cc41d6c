"""Monte Carlo robustness campaigns: FT vs PD over uncertainty, faults and disturbances.

A campaign draws N runs from a seeded distribution (:data:`KNOBS`), flies each draw with
the finite-time controller (16), (32) and with the PD baseline of Remark 3 (paired: the
same draw and the same sensor-noise sequence), and classifies every flight.  The closed
loop is :mod:`quadsym.faults` (the simulator's loop plus plant-side fault knobs, with the
metrics accumulated in the loop), compiled either by CasADi (``kernel="scalar"``: a
``map`` over a batch of runs of a ``mapaccum`` over time) or, by default, as a SIMD
kernel that flies 4 or 8 runs per instruction (:mod:`quadsym.campaign_kernel`).

Determinism: run i's draw comes from ``numpy.random.SeedSequence([seed, i])`` and its
noise from ``SeedSequence([seed, i, 1])``; a run is computed by the same compiled code
whichever batch, lane, worker or backend carries it, so the per-run table is identical
for any worker count and for the local and Dask backends (for one kernel; the SIMD and
scalar kernels agree to rounding, about 1e-12).

Criteria (all on the true state at the samples t_k = k h, k = 0 .. n-1):

* **converged**: not frozen, and every axis error |p_i - p_d,i| stays <= ``band`` from
  its convergence time t_conv,i on, with t_conv,i <= T - ``hold``  (T = n h).
  t_conv,i = (last sample with |e_i| > band) + h, or 0 if never outside.
* **failure class** of a run that did not converge, the first that applies:
  ``numerical`` (a non-finite state or command, or the batch raised), ``diverged``
  (|p - p_d|_inf > ``div_pos`` or |Omega|_inf > ``div_rate``), ``attitude`` (outside
  Assumption 1 at a sample of the final ``window`` -- |phi|, |theta| < pi/2 is
  R33 = cos(phi) cos(theta) > 0, i.e. tilt < 90 deg -- or never inside it), ``saturated``
  (a rotor command was clipped in at least ``sat_frac`` of the samples), else
  ``not_converged`` (none of the above: slow, or a steady offset larger than the band).
  Excursions that were recovered from are reported, not classified: ``beyond_a1_frac``
  (time outside Assumption 1, a start upside down included) and ``a1_exit_frac`` (time
  outside it after having been inside: a flip in flight).
  A converged run has class ``none``.
"""
import json
import math
import os
import sys
import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from . import campaign_kernel, faults
from .simulation import MAX_SAMPLES
from .params import (CONTROLLERS, DISTURBANCE_MODES, OMEGA_D_MODES, ControllerConfig, Params,
                     controller_theta, plant_theta)

# ---- knobs -----------------------------------------------------------------------------

#: name -> (unit, upper bound (exclusive if the name is in _OPEN), meaning).  Every knob is
#: 0 by default (the paper's scenario); u ~ U(-1, 1) and v ~ U(0, 1) are per-run draws.
KNOBS = {
    "mass": ("relative", 1.0, "true m = m (1 + s u)"),
    "inertia": ("relative", 1.0, "each principal moment Jii (1 + s u_i), independently"),
    "b": ("relative", 1.0, "true rotor lift coefficient b (1 + s u)"),
    "kappa": ("relative", 1.0, "true rotor drag coefficient kappa (1 + s u)"),
    "attitude": ("deg", 180.0, "q0 = r (x) q0_paper, r uniform over rotations of angle <= s, "
                 "sign of q0 random when s > 0 (s = 180: uniform over all attitudes)"),
    "position": ("m", math.inf, "p0 = p0_paper + s u (per axis)"),
    "velocity": ("m/s", math.inf, "v0 = s u (per axis)"),
    "target": ("m", math.inf, "set-point p_d = (2, 2, -3) + s u (per axis)"),
    "dist_amp": ("relative", 1.0, "disturbance amplitudes A_i (1 + s u_i) (needs --disturbance)"),
    "dist_freq": ("relative", 1.0, "disturbance frequencies w_i (1 + s u_i) (needs --disturbance)"),
    "motor_lag": ("s", math.inf, "first-order motor time constant tau_m = s v"),
    "loe": ("fraction", 1.0, "one rotor (uniform among 4) loses s v of its effectiveness"),
    "omega_max": ("relative", 1.0, "true top rotor speed omega_max (1 - s v)"),
    "omega_min": ("rad/s", math.inf, "true idle rotor speed s v (>= the nominal omega_min)"),
    "noise_pos": ("m", math.inf, "position noise, standard deviation s v"),
    "noise_vel": ("m/s", math.inf, "velocity noise, standard deviation s v"),
    "noise_att": ("rad", math.inf, "attitude noise (small rotation per axis), std s v"),
    "noise_rate": ("rad/s", math.inf, "body-rate noise, standard deviation s v"),
    "delay": ("probability", 1.0, "one-sample actuation delay with probability s"),
}
_OPEN = {"mass", "inertia", "b", "kappa", "dist_amp", "dist_freq", "omega_max"}

#: Drawn quantities, in the order they are drawn from each run's generator (fixed, so
#: switching one knob on does not change the others' draws).
DRAW_NAMES = (
    "m", "Jxx", "Jyy", "Jzz", "b", "kappa",
    "q0", "q1", "q2", "q3", "tilt0_deg",
    "px0", "py0", "pz0", "vx0", "vy0", "vz0", "xd", "yd", "zd",
    "dist_amp_1", "dist_amp_2", "dist_amp_3", "dist_freq_1", "dist_freq_2", "dist_freq_3",
    "tau_m", "loe_rotor", "loe", "omega_max_p", "omega_min_p",
    "noise_pos", "noise_vel", "noise_att", "noise_rate", "delay",
)
_NUNIFORM = 40  # uniforms drawn per run (some spare, so the stream layout can grow)

FAILURE_CLASSES = ("none", "numerical", "diverged", "attitude", "saturated", "not_converged")


class CampaignError(ValueError):
    """Bad campaign input (the command exits with code 2 before any work)."""


def parse_knobs(items):
    """``["mass=0.1", "attitude=180,loe=0.5"]`` -> {"mass": 0.1, ...}; checks names and ranges."""
    out = {}
    for item in items or ():
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            name, sep, val = part.partition("=")
            name = name.strip()
            if not sep:
                raise CampaignError(f"knob {part!r} must be NAME=VALUE")
            try:
                out[name] = float(val)
            except ValueError:
                raise CampaignError(f"knob {name} = {val!r} is not a number") from None
    check_knobs(out)
    return out


def check_knobs(knobs):
    for name, s in knobs.items():
        if name not in KNOBS:
            raise CampaignError(f"unknown knob {name!r}; known: {', '.join(KNOBS)}")
        unit, hi, _ = KNOBS[name]
        if not math.isfinite(s):
            raise CampaignError(f"knob {name} = {s!r} must be finite")
        if s < 0:
            raise CampaignError(f"knob {name} = {s!r} must be >= 0 (a spread or a maximum)")
        if (name in _OPEN and s >= hi) or s > hi:
            rel = "<" if name in _OPEN else "<="
            raise CampaignError(f"knob {name} = {s!r} must be {rel} {hi:g} ({unit})")


@dataclass(frozen=True)
class Criteria:
    """How runs are judged (see the module docstring).

    Parameters
    ----------
    band : float
        Convergence band on each axis error (m).
    hold : float
        A converged run stays in the band for at least this long at the end (s).
    div_pos : float
        |p - p_d|_inf beyond this (m) is "diverged".
    div_rate : float
        |Omega|_inf beyond this (rad/s) is "diverged".
    sat_frac : float
        Fraction of samples with a clipped rotor command that makes a run "saturated".
    window : float
        The last ``window`` seconds give the residual error band and the final-attitude check.
    """

    band: float = 0.05       # m, convergence band on each axis error
    hold: float = 2.0        # s, a converged run stays in the band for at least this long
    div_pos: float = 50.0    # m, |p - p_d|_inf beyond this is "diverged"
    div_rate: float = 100.0  # rad/s, |Omega|_inf beyond this is "diverged"
    sat_frac: float = 0.5    # fraction of samples with a clipped rotor for "saturated"
    window: float = 5.0      # s, residual error band: max error over the last `window` s

    def __post_init__(self):
        for name in ("band", "hold", "div_pos", "div_rate", "sat_frac", "window"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise CampaignError(f"Criteria.{name} = {v!r} must be a finite number > 0")
        if self.sat_frac > 1:
            raise CampaignError(f"Criteria.sat_frac = {self.sat_frac!r} must be <= 1")


@dataclass(frozen=True)
class CampaignSpec:
    """A campaign: N draws flown by each controller in ``controllers``.

    Parameters
    ----------
    n : int
        Number of draws (>= 1); each is flown by every controller (paired).
    seed : int
        Seed (>= 0); draw i comes from ``SeedSequence([seed, i])``.
    duration : float
        Seconds per run.
    rate_hz : float
        Controller rate (Hz); the plant is integrated over each period (RK4, ZOH).
    knobs : dict or tuple of (name, value)
        Spreads and fault maxima, see :data:`KNOBS`; all 0 is the paper's scenario.
    disturbance : "none", "torque" or "accel"
        Section 4.2's d(t) in the plant (as in :func:`quadsym.simulate`).
    omega_d : str
        How the controller obtains Omega_d (:data:`quadsym.params.OMEGA_D_MODES`).
    controllers : tuple of "ft", "pd"
        The controllers that fly every draw.
    criteria : Criteria
        Convergence band, hold, divergence bounds, saturation fraction, residual window.
    batch : int
        Runs per native call.
    segment : int
        Samples per native call.
    kernel : "auto", "avx512", "avx2" or "scalar"
        The compiled loop (:mod:`quadsym.campaign_kernel`).
    """

    n: int = 100
    seed: int = 0
    duration: float = 20.0          # s
    rate_hz: float = 1000.0         # Hz
    knobs: tuple = ()               # ((name, value), ...); see KNOBS
    disturbance: str = "none"       # DISTURBANCE_MODES: section 4.2's d(t) in the plant
    omega_d: str = ControllerConfig.omega_d   # the controller's default mode
    controllers: tuple = CONTROLLERS
    criteria: Criteria = field(default_factory=Criteria)
    batch: int = 16                 # runs per native call
    segment: int = 1000             # samples per native call
    kernel: str = "auto"            # campaign_kernel.KERNELS

    def __post_init__(self):
        if isinstance(self.knobs, dict):
            object.__setattr__(self, "knobs", tuple(sorted(self.knobs.items())))
        check_knobs(dict(self.knobs))
        if not (isinstance(self.n, (int, np.integer)) and self.n >= 1):
            raise CampaignError(f"N = {self.n!r} must be an integer >= 1")
        if not (isinstance(self.seed, (int, np.integer)) and self.seed >= 0):
            raise CampaignError(f"seed = {self.seed!r} must be an integer >= 0")
        for name in ("duration", "rate_hz"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise CampaignError(f"{name} = {v!r} must be a finite number > 0")
        if self.disturbance not in DISTURBANCE_MODES:
            raise CampaignError(f"disturbance = {self.disturbance!r} must be one of {DISTURBANCE_MODES}")
        if self.omega_d not in OMEGA_D_MODES:
            raise CampaignError(f"omega_d = {self.omega_d!r} must be one of {OMEGA_D_MODES}")
        if not self.controllers or any(c not in CONTROLLERS for c in self.controllers):
            raise CampaignError(f"controllers = {self.controllers!r} must be from {CONTROLLERS}")
        for name in ("batch", "segment"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise CampaignError(f"{name} = {v!r} must be an integer >= 1")
        if self.kernel not in campaign_kernel.KERNELS:
            raise CampaignError(f"kernel = {self.kernel!r} must be one of {campaign_kernel.KERNELS}")
        samples = self.duration * self.rate_hz
        if not (math.isfinite(samples) and int(round(samples)) <= MAX_SAMPLES):
            raise CampaignError(f"duration * rate = {samples:.6g} samples per run must be <= "
                                f"{MAX_SAMPLES:,} (as quadsym.simulate; a run would not end)")
        if self.n_samples < 1:
            raise CampaignError(f"duration * rate = {samples!r} must be >= 1 sample")
        if self.criteria.hold >= self.duration:
            raise CampaignError(f"hold = {self.criteria.hold!r} s must be < duration = {self.duration!r} s")
        d = dict(self.knobs)
        if self.disturbance == "none" and (d.get("dist_amp", 0) or d.get("dist_freq", 0)):
            raise CampaignError("knobs dist_amp/dist_freq need --disturbance torque or accel")
        Params(config=replace(Params().config, rate_hz=float(self.rate_hz), omega_d=self.omega_d))

    @property
    def n_samples(self):
        return int(round(self.duration * self.rate_hz))

    @property
    def h(self):
        return 1.0 / self.rate_hz

    def knob(self, name):
        return dict(self.knobs).get(name, 0.0)

    def params(self):
        p = Params()
        return replace(p, config=replace(p.config, rate_hz=float(self.rate_hz), omega_d=self.omega_d))

    def loop_spec(self, controller, draws=None):
        """The loop structure for ``controller``; noise and lag terms are built in when a
        knob asks for them or (constructed ``draws``) a draw has them."""
        p = self.params()
        k = self.knob
        noise = ("noise_pos", "noise_vel", "noise_att", "noise_rate")
        drawn = (lambda n: bool(np.any(np.asarray(draws[n]) != 0))) if draws is not None else (lambda n: False)
        return faults.LoopSpec(
            exponents=p.gains_for(controller).exponents(), omega_d_mode=self.omega_d,
            exact_floor=p.config.exact_floor, with_disturbance=self.disturbance != "none",
            with_noise=any(k(n) > 0 or drawn(n) for n in noise),
            with_lag=k("motor_lag") > 0 or drawn("tau_m"), segment=min(self.segment, self.n_samples), batch=self.batch,
            kernel=campaign_kernel.resolve_kernel(self.kernel))


# ---- sampling --------------------------------------------------------------------------

def _random_rotation(u3, max_angle):
    """Unit quaternion uniform over rotations with angle <= max_angle (rad), from 3
    uniforms: the rotation angle has density (1 - cos a)/pi on [0, pi] (Haar measure),
    sampled by inverting its CDF restricted to [0, max_angle]; the axis is uniform."""
    from scipy.optimize import brentq
    cdf = lambda a: (a - math.sin(a)) / math.pi
    target = u3[0] * cdf(max_angle)
    a = 0.0 if target <= 0 else brentq(lambda x: cdf(x) - target, 0.0, max_angle, xtol=1e-14)
    z = 2 * u3[1] - 1
    phi = 2 * math.pi * u3[2]
    r = math.sqrt(max(0.0, 1 - z * z))
    axis = np.array([r * math.cos(phi), r * math.sin(phi), z])
    return np.concatenate([[math.cos(a / 2)], math.sin(a / 2) * axis])


def _qmul(a, b):
    a0, av, b0, bv = a[0], a[1:], b[0], b[1:]
    return np.concatenate([[a0 * b0 - av @ bv], a0 * bv + b0 * av + np.cross(av, bv)])


def sample_draws(spec):
    """The N draws of a campaign: a dict of arrays (N,) keyed by :data:`DRAW_NAMES`."""
    p = spec.params()
    v, sc = p.vehicle, p.scenario
    k = spec.knob
    J = v.J_matrix
    amp0 = np.array(sc.disturbance_amplitude) if spec.disturbance != "none" else np.zeros(3)
    freq0 = np.array(sc.disturbance_frequency)
    out = np.empty((spec.n, len(DRAW_NAMES)))
    for i in range(spec.n):
        rng = np.random.default_rng(np.random.SeedSequence([spec.seed, i]))
        u = rng.random(_NUNIFORM)
        s = 2 * u - 1  # U(-1, 1)
        row = [v.m * (1 + k("mass") * s[0]),
               J[0, 0] * (1 + k("inertia") * s[1]), J[1, 1] * (1 + k("inertia") * s[2]),
               J[2, 2] * (1 + k("inertia") * s[3]),
               v.b * (1 + k("b") * s[4]), v.kappa * (1 + k("kappa") * s[5])]
        q = np.array(sc.q0)
        if k("attitude") > 0:
            r = _random_rotation(u[6:9], math.radians(k("attitude")))
            q = _qmul(r, q)
            q = q / np.linalg.norm(q) * (1.0 if u[9] < 0.5 else -1.0)
        r33 = q[0] ** 2 - q[1] ** 2 - q[2] ** 2 + q[3] ** 2
        row += list(q) + [math.degrees(math.acos(min(1.0, max(-1.0, r33))))]
        row += list(np.array(sc.p0) + k("position") * s[10:13])
        row += list(np.array(sc.v0) + k("velocity") * s[13:16])
        row += list(np.array(sc.references[0][1]) + k("target") * s[16:19])
        row += list(amp0 * (1 + k("dist_amp") * s[19:22]))
        row += list(freq0 * (1 + k("dist_freq") * s[22:25]))
        row += [k("motor_lag") * u[25], float(min(3, int(u[26] * 4))), k("loe") * u[27],
                v.omega_max * (1 - k("omega_max") * u[28]),
                max(v.omega_min, k("omega_min") * u[29])]
        row += [k("noise_pos") * u[30], k("noise_vel") * u[31], k("noise_att") * u[32],
                k("noise_rate") * u[33], float(u[34] < k("delay"))]
        out[i] = row
    return {name: out[:, j] for j, name in enumerate(DRAW_NAMES)}


def run_vectors(spec, draws):
    """Per-run inputs of the campaign loop: (acc0 (N, NACC), run (N, NRUN)) and the shared
    criteria vector.  The controller's theta_c is nominal (:func:`controller_theta`)."""
    p = spec.params()
    v, sc = p.vehicle, p.scenario
    n = spec.n
    acc0 = np.empty((n, faults.NACC))
    run = np.empty((n, faults.NRUN))
    h = spec.h
    scen = replace(sc, disturbance=spec.disturbance)
    for i in range(n):
        d = {k: draws[k][i] for k in DRAW_NAMES}
        J = np.array(v.J)
        J[0, 0], J[1, 1], J[2, 2] = d["Jxx"], d["Jyy"], d["Jzz"]
        veh = replace(v, m=d["m"], b=d["b"], kappa=d["kappa"], J=tuple(map(tuple, J)))
        eff = np.ones(4)
        eff[int(d["loe_rotor"])] = 1.0 - d["loe"]
        s_i = replace(scen, disturbance_amplitude=(d["dist_amp_1"], d["dist_amp_2"], d["dist_amp_3"]),
                      disturbance_frequency=(d["dist_freq_1"], d["dist_freq_2"], d["dist_freq_3"]))
        thp = plant_theta(veh, s_i, eff)
        tau = d["tau_m"]
        lag = [1.0, math.exp(-h / (2 * tau)), math.exp(-h / tau)] if tau > 0 else [0.0, 0.0, 0.0]
        run[i] = np.concatenate([thp, [d["xd"], d["yd"], d["zd"]],
                                 [d["omega_min_p"], d["omega_max_p"]], lag,
                                 [d["delay"], d["noise_pos"], d["noise_vel"], d["noise_att"],
                                  d["noise_rate"]]])
        x0 = np.array([d["px0"], d["py0"], d["pz0"], d["vx0"], d["vy0"], d["vz0"],
                       d["q0"], d["q1"], d["q2"], d["q3"], *sc.omega0])
        acc0[i] = faults.initial_accumulator(x0, v.hover_rotor_speed)
    c = spec.criteria
    crit = np.array([c.band, c.div_pos, c.div_rate, spec.duration - c.window if c.window < spec.duration else 0.0,
                     spec.n_samples], dtype=float)
    return acc0, run, crit


# ---- running ---------------------------------------------------------------------------

def _message(exc):
    text = str(exc).strip()
    return f"{type(exc).__name__}: {text.splitlines()[-1] if text else ''}"


def run_draws(loop_specs, thcs, crit, acc0, run, noise_keys, n_segments):
    """Fly up to ``batch`` draws with each controller's loop (paired: the same draws and
    the same noise) through ``n_segments`` native calls each.

    ``noise_keys`` is a list of (seed, run index); when the loops have a noise input each
    run's noise is drawn from ``SeedSequence([seed, i, 1])``, one (segment, 12) block per
    call, once for all controllers.  Returns one ``(acc (b, NACC), error)`` per loop; on
    an exception ``acc`` is NaN and ``error`` its one-line message (the campaign records
    those runs as numerical).  Never raises.
    """
    b = acc0.shape[0]
    B, L = loop_specs[0].batch, loop_specs[0].segment
    pad = B - b
    stop = faults.acc_index("stop")
    state = []
    for ls in loop_specs:
        try:
            fn = campaign_kernel.batch_callable(ls)
            acc = np.vstack([acc0, np.repeat(acc0[:1], pad, 0)]) if pad else acc0.copy()
            state.append({"fn": fn, "acc": acc, "err": None, "done": False})
        except Exception as exc:  # recorded, never raised: a batch must not stop a campaign
            state.append({"err": _message(exc), "done": True})
    try:
        runs = np.vstack([run, np.repeat(run[:1], pad, 0)]) if pad else run
        gens = None
        if any(ls.with_noise for ls in loop_specs):
            gens = [np.random.default_rng(np.random.SeedSequence([s, i, 1])) for s, i in noise_keys]
            noise = np.zeros((B, L, faults.NNOISE))
        for _ in range(n_segments):
            if all(st["done"] for st in state):
                break  # every run frozen: nothing left to fly
            if gens is not None:
                for j, g in enumerate(gens):
                    noise[j] = g.standard_normal((L, faults.NNOISE))
            for ls, thc, st in zip(loop_specs, thcs, state):
                if st["done"]:
                    continue
                try:
                    args = [st["acc"], runs, thc, crit] + ([noise] if ls.with_noise else [])
                    st["acc"], = st["fn"](*args)
                    st["done"] = bool(np.all(st["acc"][:b, stop] > 0))
                except Exception as exc:
                    st["err"], st["done"] = _message(exc), True
    except Exception as exc:
        for st in state:
            st["err"] = st["err"] or _message(exc)
    return [(np.full((b, faults.NACC), np.nan), st["err"]) if st["err"] else (st["acc"][:b], None)
            for st in state]


def run_batch(loop_spec, thc, crit, acc0, run, noise_keys, n_segments):
    """:func:`run_draws` for one controller: returns ``(acc (b, NACC), error)``."""
    return run_draws((loop_spec,), (thc,), crit, acc0, run, noise_keys, n_segments)[0]


class Progress:
    """A one-line progress bar on stderr (``\\r`` updates on a terminal, else every 10 %)."""

    def __init__(self, total, label="campaign", stream=None, enabled=True):
        self.total, self.label, self.done = total, label, 0
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self._last_decile = -1

    def update(self, k):
        self.done += k
        if not self.enabled:
            return
        frac = self.done / self.total
        el = time.perf_counter() - self.t0
        eta = el / frac - el if frac > 0 else float("nan")
        bar = "#" * int(30 * frac)
        line = f"{self.label} [{bar:<30}] {self.done}/{self.total} runs {el:6.1f} s, eta {eta:5.1f} s"
        if self.tty:
            self.stream.write("\r" + line + ("\n" if self.done >= self.total else ""))
            self.stream.flush()
        elif int(10 * frac) > self._last_decile:
            self._last_decile = int(10 * frac)
            self.stream.write(line + "\n")
            self.stream.flush()


def _tasks(spec, draws, acc0, run, crit):
    """One task per batch of draws, flying every controller (the noise is drawn once)."""
    p = spec.params()
    n_seg = -(-spec.n_samples // min(spec.segment, spec.n_samples))
    specs = tuple(spec.loop_spec(c, draws) for c in spec.controllers)
    thcs = tuple(controller_theta(p.vehicle, p.gains_for(c), p.config) for c in spec.controllers)
    for start in range(0, spec.n, spec.batch):
        end = min(spec.n, start + spec.batch)
        keys = [(spec.seed, i) for i in range(start, end)]
        yield (start, end), (specs, thcs, crit, acc0[start:end], run[start:end], keys, n_seg)


def _failed(key, n_loops, msg):
    return [(np.full((key[1] - key[0], faults.NACC), np.nan), msg)] * n_loops


def _prebuild(spec, draws=None):
    for c in spec.controllers:
        campaign_kernel.batch_callable(spec.loop_spec(c, draws))


class LocalBackend:
    """This machine: ``workers`` processes (1: in this process), each flying whole batches.

    ``start_method`` (default: fork while this process has no other threads, else spawn)
    is multiprocessing's.

    A worker that dies (e.g. a crash in native code) breaks the pool: the batches left
    are run again on a fresh pool, and if that breaks too, each alone in a pool of its
    own; a batch that kills its worker alone is recorded as ``numerical`` with the
    message, and every other batch completes.
    """

    def __init__(self, workers=None, start_method=None):
        workers = (os.cpu_count() or 1) if workers is None else workers
        if not (isinstance(workers, int) and workers >= 1):
            raise CampaignError(f"workers = {workers!r} must be an integer >= 1")
        if start_method not in (None, "fork", "spawn", "forkserver"):
            raise CampaignError(f"start_method = {start_method!r} must be fork, spawn or forkserver")
        self.workers = workers
        self.start_method = start_method

    def describe(self):
        return f"local, {self.workers} worker(s)"

    def map(self, spec, tasks, on_done, draws=None):
        _prebuild(spec, draws)  # compile once here; workers load the cached shared object
        if self.workers == 1:
            for key, args in tasks:
                on_done(key, run_draws(*args))
            return
        import multiprocessing as mp
        import threading
        from concurrent.futures import ProcessPoolExecutor, as_completed
        from concurrent.futures.process import BrokenProcessPool
        # fork is fast (no re-import, the compiled kernel is inherited); only safe while
        # this process has no other threads (e.g. a Dask client's), else spawn
        method = self.start_method or (
            "fork" if sys.platform.startswith("linux") and threading.active_count() == 1 else "spawn")
        ctx = mp.get_context(method)

        def fly(items, workers):
            """Run ``items`` in a pool; return the ones left when the pool broke."""
            left = dict(items)
            with ProcessPoolExecutor(workers, mp_context=ctx) as ex:
                futs = {ex.submit(run_draws, *args): key for key, args in left.items()}
                try:
                    for f in as_completed(futs):
                        key = futs[f]
                        on_done(key, f.result())
                        del left[key]
                except BrokenProcessPool:
                    pass
            return left

        pending = fly(tasks, self.workers)
        if pending:  # a worker died: once more on a fresh pool ...
            pending = fly(pending, self.workers)
        for key, args in pending.items():  # ... then each batch alone, to find the culprit
            if fly({key: args}, 1):
                on_done(key, _failed(key, len(spec.controllers), "worker process died (BrokenProcessPool)"))


def _probe(address, timeout):
    """Fail fast on a tcp:// scheduler nobody listens at (Client would retry until timeout)."""
    import socket
    from urllib.parse import urlsplit
    if not isinstance(address, str) or "://" in address and not address.startswith("tcp://"):
        return
    u = urlsplit(address if "://" in address else "tcp://" + address)
    try:
        host, port = u.hostname, u.port
    except ValueError:
        raise CampaignError(f"scheduler address {address!r} is not host:port") from None
    if not host or not port:
        raise CampaignError(f"scheduler address {address!r} must be tcp://HOST:PORT")
    try:
        socket.create_connection((host, port), timeout=timeout).close()
    except OSError as exc:
        raise CampaignError(f"scheduler {address!r} is unreachable: {exc.strerror or exc}") from None


class DaskBackend:
    """A Dask distributed cluster at ``address`` (or an existing ``distributed.Client``)."""

    def __init__(self, address, timeout=5):
        try:
            from distributed import Client
        except ImportError as exc:
            raise CampaignError("--scheduler needs dask[distributed] (pip install 'quadsym[dask]')") from exc
        if isinstance(address, Client):
            self.client, self._own = address, False
        else:
            _probe(address, timeout)
            try:
                self.client = Client(address, timeout=timeout, set_as_default=False)
            except Exception as exc:
                raise CampaignError(f"scheduler {address!r} is unreachable: "
                                    f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None
            self._own = True
        self.address = self.client.scheduler.address

    def describe(self):
        n = len(self.client.scheduler_info().get("workers", {}))
        return f"dask {self.address}, {n} worker(s)"

    def map(self, spec, tasks, on_done, draws=None):
        from distributed import as_completed
        futs = {}
        for key, args in tasks:
            futs[self.client.submit(run_draws, *args, pure=False)] = key
        for f in as_completed(list(futs)):
            key = futs[f]
            try:
                on_done(key, f.result())
            except Exception as exc:  # a lost worker or a task that could not run
                on_done(key, _failed(key, len(spec.controllers), f"dask task failed: {_message(exc)}"))

    def close(self):
        if self._own:
            self.client.close()


def run_campaign(spec, backend=None, progress=True, draws=None):
    """Fly a campaign: every draw with every controller of ``spec``.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (N, seed, knobs, criteria, kernel ...).
    backend : LocalBackend or DaskBackend, optional
        Where the batches run; default :class:`LocalBackend` with all cores.
    progress : bool
        Draw a progress bar on stderr.
    draws : dict, optional
        Arrays (N,) over :data:`DRAW_NAMES` that replace the sampled draws (constructed
        cases); noise and lag terms are built in if a draw asks for them.

    Returns
    -------
    CampaignResult
        ``table[controller]`` holds the outcome columns (:data:`OUTCOME_NAMES`, plus
        ``final_pos`` (N, 3) in m); ``draws`` the draws; ``wall`` the run time in s.
    """
    backend = LocalBackend() if backend is None else backend
    if draws is None:
        draws = sample_draws(spec)
    else:
        missing = [k for k in DRAW_NAMES if k not in draws]
        if missing:
            raise CampaignError(f"draws lack {missing}")
        draws = {k: np.asarray(draws[k], dtype=float).reshape(-1) for k in DRAW_NAMES}
        if any(v.size != spec.n for v in draws.values()):
            raise CampaignError(f"every draw column must have N = {spec.n} values")
    acc0, run, crit = run_vectors(spec, draws)
    finals = {c: np.full((spec.n, faults.NACC), np.nan) for c in spec.controllers}
    errors = {c: np.full(spec.n, "", dtype=object) for c in spec.controllers}
    bar = Progress(spec.n * len(spec.controllers), enabled=progress)

    def on_done(key, results):
        start, end = key
        for c, (acc, err) in zip(spec.controllers, results):
            finals[c][start:end] = acc
            if err:
                errors[c][start:end] = err
            bar.update(end - start)

    t0 = time.perf_counter()
    backend.map(spec, _tasks(spec, draws, acc0, run, crit), on_done, draws)
    wall = time.perf_counter() - t0
    table = {c: classify(spec, finals[c], errors[c]) for c in spec.controllers}
    return CampaignResult(spec, draws, table, wall, backend.describe())


# ---- classification --------------------------------------------------------------------

#: Per-run outcome columns (per controller) of the table.
OUTCOME_NAMES = ("converged", "failure", "t_conv_x", "t_conv_y", "t_conv_z", "t_conv",
                 "peak_tilt_deg", "beyond_a1_frac", "a1_exit_frac", "peak_rotor_speed", "sat_frac",
                 "res_x", "res_y", "res_z", "res_norm", "peak_rate", "t_stop", "error")


def classify(spec, acc, errors):
    """Outcome columns (dict of arrays) from the final accumulators ``acc`` (N, NACC)."""
    I = faults.acc_index
    h, n, T = spec.h, spec.n_samples, spec.n_samples * spec.h
    crit = spec.criteria
    stop = acc[:, I("stop")]
    cause = acc[:, I("cause")]
    t_stop = acc[:, I("t_stop")]
    broken = ~np.all(np.isfinite(acc[:, I("stop"):]), axis=1) | (np.asarray(errors) != "")
    flown = np.where(stop > 0, np.round(t_stop / h), n)
    flown = np.where(flown > 0, flown, 1)
    t_conv = {}
    for a in "xyz":
        t_out = acc[:, I(f"t_out_{a}")]
        t_conv[a] = np.where(t_out >= 0, t_out + h, 0.0)
    t_max = np.maximum.reduce([t_conv[a] for a in "xyz"])
    converged = (~broken) & (stop == 0) & (t_max <= T - crit.hold + 1e-9 * h)
    sat_frac = acc[:, I("n_sat")] / flown
    a1 = acc[:, I("n_beyond_a1")]
    a1_end = (acc[:, I("n_a1_window")] > 0) | (acc[:, I("a1_entered")] == 0)
    fail = np.full(spec.n, "not_converged", dtype=object)
    fail[sat_frac >= crit.sat_frac] = "saturated"
    fail[a1_end] = "attitude"
    fail[(stop > 0) & (cause == 2)] = "diverged"
    fail[broken | ((stop > 0) & (cause == 1))] = "numerical"
    fail[converged] = "none"
    nanc = lambda x: np.where(converged, x, np.nan)
    xf = acc[:, 0:3]
    out = {
        "converged": converged,
        "failure": fail,
        "t_conv_x": nanc(t_conv["x"]), "t_conv_y": nanc(t_conv["y"]), "t_conv_z": nanc(t_conv["z"]),
        "t_conv": nanc(t_max),
        "peak_tilt_deg": np.degrees(np.arccos(np.clip(acc[:, I("min_r33")], -1, 1))),
        "beyond_a1_frac": a1 / flown,
        "a1_exit_frac": acc[:, I("n_a1_exits")] / flown,
        "peak_rotor_speed": acc[:, I("peak_w")],
        "sat_frac": sat_frac,
        "res_x": acc[:, I("res_x")], "res_y": acc[:, I("res_y")], "res_z": acc[:, I("res_z")],
        "res_norm": acc[:, I("res_norm")],
        "peak_rate": acc[:, I("peak_rate")],
        "final_pos": xf,
        "t_stop": np.where(stop > 0, t_stop, np.nan),
        "error": np.asarray(errors, dtype=object),
    }
    for k in ("res_x", "res_y", "res_z", "res_norm"):
        out[k] = np.where((stop > 0) | broken, np.nan, out[k])
    return out


# ---- statistics ------------------------------------------------------------------------

def wilson(k, n, z=1.959963984540054):
    """Wilson score interval (95 %) for a binomial proportion k/n."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    den = 1 + z * z / n
    c = (p + z * z / (2 * n)) / den
    hw = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, c - hw), min(1.0, c + hw))


def newcombe_paired(a, b, c, d, z=1.959963984540054):
    """95 % CI of p1 - p2 for paired proportions (Newcombe 1998, method 10).

    a: both succeed, b: only 1, c: only 2, d: neither.
    """
    n = a + b + c + d
    p1, p2 = (a + b) / n, (a + c) / n
    l1, u1 = wilson(a + b, n, z)
    l2, u2 = wilson(a + c, n, z)
    denom = (a + b) * (c + d) * (a + c) * (b + d)
    phi = 0.0 if denom == 0 else (a * d - b * c) / math.sqrt(denom)
    if a * d - b * c > 0:
        phi = max(0.0, (a * d - b * c - n / 2) / math.sqrt(denom))
    dd = p1 - p2
    lo = dd - math.sqrt(max(0.0, (p1 - l1) ** 2 - 2 * phi * (p1 - l1) * (u2 - p2) + (u2 - p2) ** 2))
    hi = dd + math.sqrt(max(0.0, (p2 - l2) ** 2 - 2 * phi * (p2 - l2) * (u1 - p1) + (u1 - p1) ** 2))
    return (max(-1.0, lo), min(1.0, hi))


def _mean_ci(x):
    from scipy import stats
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return dict(n=0, mean=None, median=None, ci95=None)
    m = float(x.mean())
    if x.size > 1:
        hw = float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
        ci = [m - hw, m + hw]
    else:
        ci = None
    return dict(n=int(x.size), mean=m, median=float(np.median(x)), ci95=ci)


def summarize(result):
    """The JSON summary (its keys: docs/campaigns.md, Outputs)."""
    from scipy import stats
    spec, tab = result.spec, result.table
    out = {"spec": _spec_json(spec), "kernel": campaign_kernel.resolve_kernel(spec.kernel),
           "backend": result.backend, "wall_s": result.wall, "controllers": {}}
    for c, t in tab.items():
        k = int(t["converged"].sum())
        cls = {f: int((t["failure"] == f).sum()) for f in FAILURE_CLASSES}
        med = lambda x: None if not np.isfinite(x).any() else float(np.nanmedian(x))
        pct = lambda x, q: None if not np.isfinite(x).any() else float(np.nanpercentile(x, q))
        out["controllers"][c] = {
            "n": spec.n, "converged": k, "success_rate": k / spec.n,
            "success_ci95": list(wilson(k, spec.n)), "failures": cls,
            "t_conv_median_s": med(t["t_conv"]), "t_conv_p90_s": pct(t["t_conv"], 90),
            "res_norm_median_m": med(t["res_norm"]), "res_norm_p90_m": pct(t["res_norm"], 90),
            "peak_tilt_median_deg": med(t["peak_tilt_deg"]),
            "left_a1_in_flight": int(np.sum(t["a1_exit_frac"] > 0)),
            "left_a1_in_flight_converged": int(np.sum((t["a1_exit_frac"] > 0) & t["converged"])),
            "peak_rotor_speed_max": float(np.nanmax(t["peak_rotor_speed"])) if np.isfinite(t["peak_rotor_speed"]).any() else None,
            "sat_frac_mean": float(np.nanmean(t["sat_frac"])) if np.isfinite(t["sat_frac"]).any() else None,
        }
    if "ft" in tab and "pd" in tab:
        f, p = tab["ft"]["converged"], tab["pd"]["converged"]
        a, b, c, d = (int(np.sum(f & p)), int(np.sum(f & ~p)), int(np.sum(~f & p)), int(np.sum(~f & ~p)))
        pval = float(stats.binomtest(b, b + c, 0.5).pvalue) if b + c > 0 else 1.0
        both = f & p
        out["paired"] = {
            "both_converged": a, "ft_only": b, "pd_only": c, "neither": d,
            "success_diff_ft_minus_pd": (a + b - a - c) / spec.n,
            "success_diff_ci95": list(newcombe_paired(a, b, c, d)),
            "mcnemar_exact_p": pval,
            "t_conv_diff_ft_minus_pd_s": _mean_ci((tab["ft"]["t_conv"] - tab["pd"]["t_conv"])[both]),
            "ft_faster_frac": float(np.mean(tab["ft"]["t_conv"][both] < tab["pd"]["t_conv"][both])) if a else None,
            "res_norm_diff_ft_minus_pd_m": _mean_ci((tab["ft"]["res_norm"] - tab["pd"]["res_norm"])[both]),
            "res_norm_ratio_ft_over_pd_median": (float(np.median(tab["ft"]["res_norm"][both] / np.maximum(tab["pd"]["res_norm"][both], 1e-300))) if a else None),
        }
    return out


def _spec_json(spec):
    d = asdict(spec)
    d["knobs"] = dict(spec.knobs)
    d["controllers"] = list(spec.controllers)
    d["n_samples"] = spec.n_samples
    return d


# ---- outputs ---------------------------------------------------------------------------

@dataclass
class CampaignResult:
    spec: CampaignSpec
    draws: dict
    table: dict          # controller -> outcome columns (OUTCOME_NAMES)
    wall: float          # s, wall time of the runs (sampling and outputs excluded)
    backend: str

    def rows(self):
        """Per-run table: header and rows (one per draw and controller)."""
        header = ["draw", "controller", *DRAW_NAMES, *OUTCOME_NAMES, "final_x", "final_y", "final_z"]
        rows = []
        for c, t in self.table.items():
            for i in range(self.spec.n):
                r = [i, c, *(self.draws[k][i] for k in DRAW_NAMES)]
                r += [t[n][i] for n in OUTCOME_NAMES]
                r += list(t["final_pos"][i])
                rows.append(r)
        return header, rows

    def write_csv(self, path):
        import csv
        header, rows = self.rows()
        with open(path, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            for r in rows:
                w.writerow([_fmt(v) for v in r])

    def write(self, out_dir, plots=True):
        """runs.csv, summary.json, summary.md and (``plots``) PNG figures in ``out_dir``."""
        os.makedirs(out_dir, exist_ok=True)
        self.write_csv(os.path.join(out_dir, "runs.csv"))
        s = summarize(self)
        with open(os.path.join(out_dir, "summary.json"), "w") as fh:
            json.dump(s, fh, indent=2)
        with open(os.path.join(out_dir, "summary.md"), "w") as fh:
            fh.write(markdown(s))
        files = ["runs.csv", "summary.json", "summary.md"]
        if plots:
            files += self.plot(out_dir)
        return files, s

    def plot(self, out_dir):
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        written = []
        colors = {"ft": "C0", "pd": "C1"}
        fig, axs = plt.subplots(1, 4, figsize=(16, 3.6))
        for ax, (col, lab) in zip(axs, (("t_conv", "convergence time (s)"),
                                         ("res_norm", "residual |p - p_d| (m), last window"),
                                         ("peak_tilt_deg", "peak tilt (deg)"),
                                         ("sat_frac", "fraction of samples saturated"))):
            vals = {c: t[col][np.isfinite(t[col])] for c, t in self.table.items()}
            allv = np.concatenate(list(vals.values())) if vals else np.array([])
            if allv.size:
                if col == "res_norm" and np.all(allv > 0):
                    bins = np.logspace(np.log10(allv.min()), np.log10(allv.max() * 1.0001), 30)
                    ax.set_xscale("log")
                else:
                    bins = np.linspace(allv.min(), allv.max() + 1e-12, 30)
                for c, v in vals.items():
                    ax.hist(v, bins=bins, alpha=0.55, color=colors.get(c), label=c.upper())
            ax.set_xlabel(lab)
            if ax.get_legend_handles_labels()[0]:
                ax.legend()
        axs[0].set_ylabel("runs")
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, "histograms.png"), dpi=110)
        plt.close(fig)
        written.append("histograms.png")
        active = [k for k, v in self.spec.knobs if v > 0]
        if active:
            var = {"mass": "m", "inertia": "Jxx", "b": "b", "kappa": "kappa", "attitude": "tilt0_deg",
                   "position": None, "velocity": None, "target": None, "dist_amp": "dist_amp_1",
                   "dist_freq": "dist_freq_1", "motor_lag": "tau_m", "loe": "loe",
                   "omega_max": "omega_max_p", "omega_min": "omega_min_p", "noise_pos": "noise_pos",
                   "noise_vel": "noise_vel", "noise_att": "noise_att", "noise_rate": "noise_rate",
                   "delay": "delay"}
            ncol = min(4, len(active))
            nrow = -(-len(active) // ncol)
            fig, axs = plt.subplots(nrow, ncol, figsize=(4 * ncol, 3.2 * nrow), squeeze=False)
            for ax, k in zip(axs.flat, active):
                x = self._knob_value(k, var[k])
                edges = np.unique(np.quantile(x, np.linspace(0, 1, 9)))
                if edges.size < 2:
                    edges = np.array([x.min(), x.max() + 1e-12])
                mids = 0.5 * (edges[1:] + edges[:-1])
                for c, t in self.table.items():
                    idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
                    rate = [t["converged"][idx == j].mean() if np.any(idx == j) else np.nan
                            for j in range(edges.size - 1)]
                    ax.plot(mids, rate, "o-", color=colors.get(c), label=c.upper())
                ax.set_ylim(-0.05, 1.05)
                ax.set_xlabel(f"{k} draw ({KNOBS[k][0]})" if var[k] else f"{k}: |offset| (m or m/s)")
                ax.set_ylabel("success rate")
                ax.legend()
            for ax in list(axs.flat)[len(active):]:
                ax.axis("off")
            fig.tight_layout()
            fig.savefig(os.path.join(out_dir, "success_vs_knobs.png"), dpi=110)
            plt.close(fig)
            written.append("success_vs_knobs.png")
        return written

    def _knob_value(self, k, col):
        d = self.draws
        if col is not None:
            return d[col]
        names = {"position": ("px0", "py0", "pz0"), "velocity": ("vx0", "vy0", "vz0"),
                 "target": ("xd", "yd", "zd")}[k]
        base = {"position": Params().scenario.p0, "velocity": Params().scenario.v0,
                "target": Params().scenario.references[0][1]}[k]
        return np.linalg.norm(np.column_stack([d[n] - b for n, b in zip(names, base)]), axis=1)


def _fmt(v):
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else f"{v:.10g}"
    return v


def markdown(s):
    spec = s["spec"]
    lines = [f"# Campaign: {spec['n']} draws, seed {spec['seed']}, {spec['duration']:g} s at {spec['rate_hz']:g} Hz",
             "", f"Knobs: {', '.join(f'{k}={v:g}' for k, v in spec['knobs'].items()) or 'none (paper scenario)'}; "
             f"disturbance: {spec['disturbance']}; backend: {s['backend']}; run wall time {s['wall_s']:.2f} s.", "",
             f"Converged: every axis error within {spec['criteria']['band']:g} m from t_conv on, "
             f"t_conv <= T - {spec['criteria']['hold']:g} s; residual = max |p - p_d| over the last "
             f"{spec['criteria']['window']:g} s. Failure classes in order of precedence "
             "(see docs/campaigns.md, Criteria).", "",
             "| controller | success | 95 % CI | " + " | ".join(FAILURE_CLASSES[1:]) +
             " | median t_conv (s) | median residual (m) | median peak tilt (deg) | left Ass. 1 in flight |",
             "|---|---|---|" + "---|" * (len(FAILURE_CLASSES) - 1) + "---|---|---|---|"]
    f = lambda v, p=3: "-" if v is None else f"{v:.{p}g}"
    for c, r in s["controllers"].items():
        lo, hi = r["success_ci95"]
        lines.append(f"| {c.upper()} | {r['success_rate']:.3f} | [{lo:.3f}, {hi:.3f}] | " +
                     " | ".join(str(r["failures"][k]) for k in FAILURE_CLASSES[1:]) +
                     f" | {f(r['t_conv_median_s'])} | {f(r['res_norm_median_m'])} | {f(r['peak_tilt_median_deg'])}"
                     f" | {r['left_a1_in_flight']} ({r['left_a1_in_flight_converged']} converged) |")
    if "paired" in s:
        p = s["paired"]
        lo, hi = p["success_diff_ci95"]
        lines += ["", "## FT vs PD, paired (same draws)", "",
                  f"- both converged {p['both_converged']}, FT only {p['ft_only']}, PD only {p['pd_only']}, "
                  f"neither {p['neither']}; success difference FT - PD = {p['success_diff_ft_minus_pd']:+.3f} "
                  f"(95 % CI [{lo:+.3f}, {hi:+.3f}], McNemar exact p = {p['mcnemar_exact_p']:.3g})."]
        d = p["t_conv_diff_ft_minus_pd_s"]
        if d["n"]:
            ci = "" if d["ci95"] is None else f", 95 % CI [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]"
            lines.append(f"- convergence time FT - PD over {d['n']} pairs: mean {d['mean']:+.3f} s{ci}, "
                         f"median {d['median']:+.3f} s; FT faster in {100 * p['ft_faster_frac']:.1f} %.")
        d = p["res_norm_diff_ft_minus_pd_m"]
        if d["n"]:
            lines.append(f"- residual error band FT - PD: median {d['median']:+.3g} m; median ratio FT/PD "
                         f"{p['res_norm_ratio_ft_over_pd_median']:.3g}.")
    return "\n".join(lines) + "\n"


# ---- command line ----------------------------------------------------------------------

def register(sub):
    """Add ``quadsym campaign`` to the ``quadsym`` subparsers."""
    from .cli import integer_at_least, positive_float
    _pos_int = integer_at_least(1)
    p = sub.add_parser("campaign", help="Monte Carlo robustness campaign, FT vs PD (paired)",
                       description=__doc__.splitlines()[0])
    p.add_argument("-n", "--n", type=_pos_int, required=True, help="number of draws (each flown by FT and PD)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=positive_float, default=20.0, help="seconds per run")
    p.add_argument("--rate", type=positive_float, default=1000.0, help="controller rate, Hz")
    p.add_argument("--knob", action="append", default=[], metavar="NAME=VALUE",
                   help="spread or fault maximum, repeatable or comma-separated; names: " + ", ".join(KNOBS))
    p.add_argument("--disturbance", choices=DISTURBANCE_MODES, default="none")
    p.add_argument("--omega-d", choices=OMEGA_D_MODES, default=ControllerConfig.omega_d)
    p.add_argument("--controllers", default="ft,pd", help="comma-separated subset of ft,pd")
    p.add_argument("--band", type=positive_float, default=Criteria.band, help="convergence band, m")
    p.add_argument("--hold", type=positive_float, default=Criteria.hold, help="s in the band at the end")
    p.add_argument("--workers", type=_pos_int, default=None, help="local worker processes (default: all cores)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler, e.g. tcp://host:8786")
    p.add_argument("--batch", type=_pos_int, default=16, help="runs per native call")
    p.add_argument("--kernel", choices=campaign_kernel.KERNELS, default="auto",
                   help="compiled loop: SIMD over runs (avx512/avx2) or CasADi's scalar C")
    p.add_argument("--out-dir", required=True)
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_main)


def _main(args):
    if args.scheduler and args.workers:
        raise CampaignError("give --workers (local) or --scheduler (Dask), not both")
    crit = Criteria(band=args.band, hold=args.hold)
    spec = CampaignSpec(n=args.n, seed=args.seed, duration=args.duration, rate_hz=args.rate,
                        knobs=parse_knobs(args.knob), disturbance=args.disturbance,
                        omega_d=args.omega_d,
                        controllers=tuple(c.strip() for c in args.controllers.split(",") if c.strip()),
                        criteria=crit, batch=args.batch, kernel=args.kernel)
    backend = DaskBackend(args.scheduler) if args.scheduler else LocalBackend(args.workers)
    try:
        _prebuild(spec)  # a loop that does not compile is reported before any run
    except Exception as exc:
        if isinstance(backend, DaskBackend):
            backend.close()
        raise CampaignError(f"building the campaign loop failed: {str(exc).splitlines()[0]}") from None
    try:
        res = run_campaign(spec, backend, progress=not args.quiet)
    finally:
        if isinstance(backend, DaskBackend):
            backend.close()
    files, s = res.write(args.out_dir, plots=not args.no_plots)
    parts = [f"{c.upper()} {r['success_rate']:.3f} [{r['success_ci95'][0]:.3f}, {r['success_ci95'][1]:.3f}]"
             for c, r in s["controllers"].items()]
    print(f"wrote {', '.join(files)} to {args.out_dir}: {spec.n} draws x {len(spec.controllers)} "
          f"controllers in {res.wall:.1f} s ({res.backend}); success {'; '.join(parts)}")
    return 0
