"""The batch runner: flies a campaign's draws, batch by batch, on a backend.

A task (:func:`fly_batch`) is one batch of up to ``spec.batch`` draws, sampled by the
task itself (:mod:`quadsym.campaign.sampling`) and flown by every controller of the spec
(paired: the same draws and the same sensor-noise sequence); a batch's outcomes are
classified when it comes back (:mod:`quadsym.campaign.outcomes`).  So the main process
holds only the draws and the outcome columns, its per-draw work is small, and the
progress bar moves from the first batch on.

Determinism: run i's draw comes from ``numpy.random.SeedSequence([seed, i])`` and its
noise from ``SeedSequence([seed, i, 1])``; a run is computed by the same compiled code
whichever batch, lane, worker or backend carries it, so the per-run table is identical
for any worker count and for the local and Dask backends (for one kernel; the SIMD and
scalar kernels agree to rounding, about 1e-12).
"""
import time
from dataclasses import dataclass

import numpy as np

from . import kernel as campaign_kernel
from . import loop
from .outcomes import classify
from .progress import Progress
from .sampling import criteria_vector, draw_names, run_vectors, sample_draws
from .spec import CampaignError, CampaignSpec


def message(exc):
    """``exc`` as one line: its type and the last line of its text.

    Parameters
    ----------
    exc : BaseException
        The exception.

    Returns
    -------
    str
        ``"TypeName: last line"``.
    """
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

    Parameters
    ----------
    loop_specs : sequence of LoopSpec
        One loop structure per controller (same ``batch`` B and ``segment`` L).
    thcs : sequence of numpy.ndarray, shape (25,)
        Each controller's theta_c (CONTROLLER_THETA_NAMES order, SI units).
    crit : numpy.ndarray, shape (5,)
        The criteria vector (:func:`quadsym.campaign.sampling.criteria_vector`: m, m,
        rad/s, s, samples).
    acc0 : numpy.ndarray, shape (b, NACC)
        Initial accumulators of the b <= B runs
        (:func:`quadsym.campaign.loop.initial_accumulator`).
    run : numpy.ndarray, shape (b, NRUN)
        Per-run parameters (:data:`quadsym.campaign.loop.RUN_PARAM_NAMES`: true plant,
        set-point in m, faults).
    noise_keys : list of (int, int)
        ``(seed, run index)`` of each run, for its noise stream.
    n_segments : int
        Native calls of ``segment`` samples each (ceil(n_samples / segment)).

    Returns
    -------
    list of (numpy.ndarray, str or None)
        Per loop, the final accumulators (b, NACC) and None, or NaN and the error message.
    """
    b = acc0.shape[0]
    B, L = loop_specs[0].batch, loop_specs[0].segment
    pad = B - b
    stop = loop.acc_index("stop")
    state = []
    for ls in loop_specs:
        try:
            fn = campaign_kernel.batch_callable(ls)
            acc = np.vstack([acc0, np.repeat(acc0[:1], pad, 0)]) if pad else acc0.copy()
            state.append({"fn": fn, "acc": acc, "err": None, "done": False})
        except Exception as exc:  # recorded, never raised: a batch must not stop a campaign
            state.append({"err": message(exc), "done": True})
    try:
        runs = np.vstack([run, np.repeat(run[:1], pad, 0)]) if pad else run
        gens = None
        if any(ls.with_noise for ls in loop_specs):
            gens = [np.random.default_rng(np.random.SeedSequence([s, i, 1])) for s, i in noise_keys]
            noise = np.zeros((B, L, loop.NNOISE))
        for _ in range(n_segments):
            if all(st["done"] for st in state):
                break  # every run frozen: nothing left to fly
            if gens is not None:
                for j, g in enumerate(gens):
                    noise[j] = g.standard_normal((L, loop.NNOISE))
            for ls, thc, st in zip(loop_specs, thcs, state):
                if st["done"]:
                    continue
                try:
                    args = [st["acc"], runs, thc, crit] + ([noise] if ls.with_noise else [])
                    st["acc"], = st["fn"](*args)
                    st["done"] = bool(np.all(st["acc"][:b, stop] > 0))
                except Exception as exc:
                    st["err"], st["done"] = message(exc), True
    except Exception as exc:
        for st in state:
            st["err"] = st["err"] or message(exc)
    return [(np.full((b, loop.NACC), np.nan), st["err"]) if st["err"] else (st["acc"][:b], None)
            for st in state]


def run_batch(loop_spec, thc, crit, acc0, run, noise_keys, n_segments):
    """:func:`run_draws` for one controller: returns ``(acc (b, NACC), error)``.

    Parameters
    ----------
    loop_spec : LoopSpec
        The controller's loop structure.
    thc : numpy.ndarray, shape (25,)
        Its theta_c (CONTROLLER_THETA_NAMES order, SI units).
    crit : numpy.ndarray, shape (5,)
        The criteria vector (:func:`quadsym.campaign.sampling.criteria_vector`).
    acc0 : numpy.ndarray, shape (b, NACC)
        Initial accumulators of the b <= B runs
        (:func:`quadsym.campaign.loop.initial_accumulator`).
    run : numpy.ndarray, shape (b, NRUN)
        Per-run parameters (:data:`quadsym.campaign.loop.RUN_PARAM_NAMES`: true plant,
        set-point in m, faults).
    noise_keys : list of (int, int)
        ``(seed, run index)`` of each run, for its noise stream.
    n_segments : int
        Native calls of ``segment`` samples each (ceil(n_samples / segment)).

    Returns
    -------
    (numpy.ndarray, str or None)
        The final accumulators (b, NACC) and None, or NaN and the error message.
    """
    return run_draws((loop_spec,), (thc,), crit, acc0, run, noise_keys, n_segments)[0]


def failed(key, n_loops, msg):
    """What :func:`fly_batch` would return for a batch ``key = (start, end)`` that could
    not be flown: no draws (the caller samples them) and NaN accumulators with ``msg``.

    Parameters
    ----------
    key : (int, int)
        ``(start, end)`` of the batch's draws.
    n_loops : int
        Number of controllers (one result each).
    msg : str
        Why the batch failed (recorded as the runs' error).

    Returns
    -------
    (None, list of (numpy.ndarray, str))
        No draws, and per loop NaN accumulators (end - start, NACC) with ``msg``.
    """
    return None, [(np.full((key[1] - key[0], loop.NACC), np.nan), msg)] * n_loops


def fly_batch(spec, start, end, loop_specs, thcs, crit, n_segments, draws=None):
    """One task, run where the backend puts it: sample draws ``start .. end - 1`` of
    ``spec`` (unless constructed ``draws`` of that batch are given), build their loop
    inputs and fly them with every loop (:func:`run_draws`).  Sampling where the batch
    is flown keeps the main process from being the bottleneck of a large cluster.

    Returns ``(draws of the batch, [(acc (b, NACC), error)] per loop)``.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    start, end : int
        The batch's draws are ``start .. end - 1`` (end - start <= ``spec.batch``).
    loop_specs : sequence of LoopSpec
        One loop structure per controller (same ``batch`` B and ``segment`` L).
    thcs : sequence of numpy.ndarray, shape (25,)
        Each controller's theta_c (CONTROLLER_THETA_NAMES order, SI units).
    crit : numpy.ndarray, shape (5,)
        The criteria vector (:func:`quadsym.campaign.sampling.criteria_vector`: m, m,
        rad/s, s, samples).
    n_segments : int
        Native calls of ``segment`` samples each.
    draws : dict, optional
        Constructed draws of this batch (arrays (end - start,)); sampled if None.

    Returns
    -------
    draws : dict of str to numpy.ndarray
        The batch's draws (:func:`quadsym.campaign.sampling.draw_names`).
    results : list of (numpy.ndarray, str or None)
        Per loop, as :func:`run_draws`.
    """
    if draws is None:
        draws = sample_draws(spec, start, end)
    acc0, run = run_vectors(spec, draws)
    keys = [(spec.seed, i) for i in range(start, end)]
    return draws, run_draws(loop_specs, thcs, crit, acc0, run, keys, n_segments)


def prebuild(spec, draws=None):
    """Build (or load from the cache) every controller's compiled loop of ``spec``.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    draws : dict, optional
        Constructed draws (arrays (N,)): their noise and lag terms are built in.
    """
    for c in spec.controllers:
        campaign_kernel.batch_callable(spec.loop_spec(c, draws))



@dataclass
class CampaignResult:
    """What a campaign produced (its outputs are written by :func:`quadsym.campaign.report.write_outputs`).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign flown.
    draws : dict of str to numpy.ndarray
        :func:`quadsym.campaign.sampling.draw_names` -> (N,) (each in its unit, e.g.
        kg, kg m^2, m, m/s, s, rad/s).
    table : dict
        Controller -> outcome columns (:data:`quadsym.campaign.outcomes.OUTCOME_NAMES`,
        and ``final_pos`` (N, 3) in m).
    wall : float
        Wall time of sampling and flying (s; writing the outputs excluded).
    backend : str
        The backend's description (``describe()``).
    """

    spec: CampaignSpec
    draws: dict          # sampling.draw_names(spec) -> (N,)
    table: dict          # controller -> outcome columns (OUTCOME_NAMES, final_pos (N, 3))
    wall: float          # s, wall time of sampling and flying (outputs excluded)
    backend: str


def batch_keys(spec):
    """The ``(start, end)`` of every batch of ``spec``, in order (the keys of its tasks).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its N and batch).

    Returns
    -------
    list of (int, int)
        Draws ``start .. end - 1`` of each batch.
    """
    return [(s, min(spec.n, s + spec.batch)) for s in range(0, spec.n, spec.batch)]


def tasks(spec, draws=None):
    """One task ``((start, end), args of fly_batch)`` per batch of draws, in order.

    ``draws`` is None (each batch is sampled by its task) or the constructed draws (N,).
    The loop structures are decided here, once for the whole campaign.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign.
    draws : dict, optional
        Constructed draws (arrays (N,)); None: each task samples its own.

    Yields
    ------
    key : (int, int)
        ``(start, end)`` of the batch's draws.
    args : tuple
        The arguments of :func:`fly_batch`.
    """
    n_seg = -(-spec.n_samples // min(spec.segment, spec.n_samples))
    specs = tuple(spec.loop_spec(c, draws) for c in spec.controllers)
    thcs = tuple(spec.theta_c(c) for c in spec.controllers)
    crit = criteria_vector(spec)
    for start, end in batch_keys(spec):
        d = None if draws is None else {k: v[start:end] for k, v in draws.items()}
        yield (start, end), (spec, start, end, specs, thcs, crit, n_seg, d)


def _constructed(spec, draws):
    missing = [k for k in draw_names(spec) if k not in draws]
    if missing:
        raise CampaignError(f"draws lack {missing}")
    draws = {k: np.asarray(draws[k], dtype=float).reshape(-1) for k in draw_names(spec)}
    if any(v.size != spec.n for v in draws.values()):
        raise CampaignError(f"every draw column must have N = {spec.n} values")
    return draws


def run_campaign(spec, backend=None, progress=True, draws=None, journal=None):
    """Fly a campaign: every draw with every controller of ``spec``.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (N, seed, knobs, criteria, kernel ...).
    backend : LocalBackend or DaskBackend, optional
        Where the batches run; default :class:`quadsym.campaign.backends.LocalBackend`
        with all cores.
    progress : bool or Progress
        Draw a progress bar on stderr (or update this
        :class:`quadsym.campaign.progress.Progress` of N x controllers runs).
    draws : dict, optional
        Arrays (N,) over :func:`quadsym.campaign.sampling.draw_names` that replace the
        sampled draws (constructed cases); noise and lag terms are built in if a draw asks
        for them.
    journal : quadsym.campaign.journal.Journal, optional
        Keeps every batch as it comes back; its ``records`` (batches kept by an
        interrupted run of the same campaign) are taken as they are, not flown again.

    Returns
    -------
    CampaignResult
        ``table[controller]`` holds the outcome columns
        (:data:`quadsym.campaign.outcomes.OUTCOME_NAMES`, plus ``final_pos`` (N, 3) in m);
        ``draws`` the draws; ``wall`` the run time in s.
    """
    if not isinstance(spec, CampaignSpec):
        raise CampaignError(f"spec = {spec!r} must be a CampaignSpec")
    if backend is None:
        from .backends import LocalBackend
        backend = LocalBackend()
    if draws is None:
        sampled = {k: np.empty(spec.n) for k in draw_names(spec)}   # filled as batches return
        source = tasks(spec)
    else:
        sampled = _constructed(spec, draws)
        source = tasks(spec, sampled)
    kept = {} if journal is None else dict(journal.records)
    if kept:
        source = (t for t in source if t[0] not in kept)
    table = {c: None for c in spec.controllers}
    flown = {c: 0 for c in spec.controllers}
    bar = progress if isinstance(progress, Progress) else Progress(spec.n * len(spec.controllers),
                                                                   enabled=bool(progress))

    def on_done(key, out):
        start, end = key
        batch_draws, results = out
        if draws is None:
            if batch_draws is None:  # a batch that could not be flown: its draws from here
                batch_draws = sample_draws(spec, start, end)
            for k in draw_names(spec):
                sampled[k][start:end] = batch_draws[k]
        for c, (acc, err) in zip(spec.controllers, results):
            errors = np.full(end - start, err or "", dtype=object)
            cols = classify(spec, acc, errors)
            if table[c] is None:
                table[c] = {k: np.empty((spec.n,) + v.shape[1:], dtype=v.dtype) for k, v in cols.items()}
            for k, v in cols.items():
                table[c][k][start:end] = v
            flown[c] += end - start
            bar.update(end - start)

    def on_done_kept(key, out):
        journal.append(key, out)        # on disk (fsynced) before it counts
        on_done(key, out)

    expected = set(batch_keys(spec))
    for key in sorted(kept):
        if key in expected:
            on_done(key, kept[key])
    t0 = time.perf_counter()
    backend.map(spec, source, on_done if journal is None else on_done_kept,
                None if draws is None else sampled)
    wall = time.perf_counter() - t0
    short = {c: k for c, k in flown.items() if k != spec.n}
    if short:  # every batch reports (flown or failed); anything else is a bug
        raise RuntimeError(f"runs reported per controller {short}, expected N = {spec.n} each")
    return CampaignResult(spec, sampled, table, wall, backend.describe())
