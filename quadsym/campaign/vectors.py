"""The order of every vector of the campaign loop (:mod:`quadsym.campaign.loop`): its
accumulator, per-run parameters, shared criteria and per-sample noise, and the
accumulator's value at the first sample.

Names and numpy only: the campaign command sizes a campaign (:mod:`quadsym.campaign.memory`)
and classifies its runs (:mod:`quadsym.campaign.outcomes`) from these orders without
importing CasADi, so that it can start the workers' fork server first.
"""
import numpy as np

from .. import layout
from ..theta import PLANT_THETA_NAMES

#: Motor speeds (the lag's state, rad/s) and the delay buffer (the previous command, rad/s).
ROTOR_STATE_NAMES = ("wm1", "wm2", "wm3", "wm4")       # motor speeds (lag state), rad/s
DELAY_NAMES = ("wp1", "wp2", "wp3", "wp4")             # delay buffer: previous command, rad/s

#: Per-run metrics accumulated in the loop (true state, samples k = 0 .. n-1).
METRIC_NAMES = (
    "stop",          # 1 once the run is frozen (numerical or diverged)
    "cause",         # 0 none, 1 numerical (non-finite state/command), 2 diverged
    "t_stop",        # s, sample time at which it was frozen (-1 if never)
    "t_out_x", "t_out_y", "t_out_z",   # s, last sample with |p_i - p_d,i| > band (-1: never)
    "min_r33",       # min over samples of R33 = cos(tilt); tilt >= 90 deg <=> R33 <= 0
    "n_beyond_a1",   # samples with R33 <= 0, i.e. outside Assumption 1 (|phi|, |theta| < pi/2)
    "a1_entered",    # 1 once a sample was inside Assumption 1 (R33 > 0)
    "n_a1_exits",    # samples outside Assumption 1 after having been inside (a flip in flight)
    "n_a1_window",   # samples outside Assumption 1 with t_k >= t_window (at the end)
    "peak_w",        # rad/s, largest rotor speed reaching the plant (after limits and lag)
    "n_sat",         # samples with a rotor command clipped (controller or true limits)
    "res_x", "res_y", "res_z",         # m, max |p_i - p_d,i| over samples t_k >= t_window
    "res_norm",      # m, max |p - p_d| (2-norm) over samples t_k >= t_window
    "peak_rate",     # rad/s, max |Omega| (2-norm)
    "res_att",       # max |e_v| of the controller's quaternion error (29) over t_k >= t_window
    "res_rate",      # rad/s, max |Omega_e| = |Omega - C Omega_d| (30) over t_k >= t_window
)
ACC_NAMES = layout.STATE_NAMES + layout.MEM_NAMES + ROTOR_STATE_NAMES + DELAY_NAMES + ("k",) + METRIC_NAMES
NACC = len(ACC_NAMES)
_I = {n: i for i, n in enumerate(ACC_NAMES)}
_M0 = _I["stop"]

FAULT_NAMES = ("omega_min_p", "omega_max_p", "lag_on", "lag_a_half", "lag_a", "delay",
               "noise_p", "noise_v", "noise_att", "noise_rate",
               "t_flip")   # s, the measured quaternion's sign flips from then on (flip "reset")
#: Per-run parameter vector: true plant, set-point, faults.
RUN_PARAM_NAMES = PLANT_THETA_NAMES + layout.REF_NAMES + FAULT_NAMES
NRUN = len(RUN_PARAM_NAMES)
#: Shared criteria: convergence band (m), divergence bounds on ``|p - p_d|_inf`` (m) and
#: ``|Omega|_inf`` (rad/s), start of the residual window (s), number of samples.
#: Samples k >= n_samples are not flown (the state and metrics are held), so a horizon
#: need not be a multiple of the segment length.
CRITERIA_NAMES = ("band", "div_pos", "div_rate", "t_window", "n_samples")
NOISE_NAMES = ("np1", "np2", "np3", "nv1", "nv2", "nv3", "na1", "na2", "na3", "nr1", "nr2", "nr3")
NNOISE = len(NOISE_NAMES)


def initial_accumulator(x0, w0):
    """Accumulator at k = 0: state ``x0`` (13), zero controller memory, motors and the
    delay buffer at ``w0`` (rad/s, the nominal hover speed), metrics at their neutral values.

    Parameters
    ----------
    x0 : array_like, shape (13,)
        Initial state: position (m), velocity (m/s), quaternion, body rate (rad/s).
    w0 : float or array_like, shape (4,)
        Initial motor speeds and delay-buffer content (rad/s).

    Returns
    -------
    numpy.ndarray, shape (NACC,)
        The accumulator, in :data:`ACC_NAMES` order.
    """
    return initial_accumulators(np.asarray(x0, dtype=float)[None], w0)[0]


def initial_accumulators(x0, w0):
    """:func:`initial_accumulator` of n runs at once.

    Parameters
    ----------
    x0 : numpy.ndarray, shape (n, 13)
        Initial states, one row per run.
    w0 : float or array_like, shape (4,)
        Initial motor speeds and delay-buffer content of every run (rad/s).

    Returns
    -------
    numpy.ndarray, shape (n, NACC)
        The accumulators, in :data:`ACC_NAMES` order.
    """
    x0 = np.asarray(x0, dtype=float)
    a = np.zeros((x0.shape[0], NACC))
    a[:, 0:layout.NX] = x0
    a[:, _I["wm1"]:_I["wm4"] + 1] = w0
    a[:, _I["wp1"]:_I["wp4"] + 1] = w0
    for n in ("t_stop", "t_out_x", "t_out_y", "t_out_z"):
        a[:, _I[n]] = -1.0
    a[:, _I["min_r33"]] = 1.0
    return a


def acc_index(name):
    """Index of ``name`` in the accumulator.

    Parameters
    ----------
    name : str
        One of :data:`ACC_NAMES`.

    Returns
    -------
    int
        Its position (raises ``KeyError`` for another name).
    """
    return _I[name]
