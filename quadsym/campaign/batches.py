"""One task of a campaign: a batch of draws, sampled and flown by every controller.

A task (:func:`fly_batch`) is one batch of up to ``spec.batch`` draws, sampled by the
task itself (:mod:`quadsym.campaign.sampling`) and flown by every controller of the spec
(paired: the same draws and the same sensor-noise sequence) in the compiled loop
(:mod:`quadsym.campaign.loop`, :mod:`quadsym.campaign.kernel`).  :func:`tasks` lists a
campaign's tasks; the backends (:mod:`quadsym.campaign.backends`) run them where they run,
and :func:`quadsym.campaign.runner.run_campaign` gathers what comes back.  So a worker
imports this module and never the runner.
"""
import numpy as np

from . import kernel as campaign_kernel
from . import vectors
from .loop_spec import fixed_mismatch
from .sampling import criteria_vector, run_vectors, sample_draws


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
    thcs : sequence of numpy.ndarray, shape (len(CONTROLLER_THETA_NAMES),)
        Each controller's theta_c (CONTROLLER_THETA_NAMES order, SI units).
    crit : numpy.ndarray, shape (5,)
        The criteria vector (:func:`quadsym.campaign.sampling.criteria_vector`: m, m,
        rad/s, s, samples).
    acc0 : numpy.ndarray, shape (b, NACC)
        Initial accumulators of the b <= B runs
        (:func:`quadsym.campaign.vectors.initial_accumulator`).
    run : numpy.ndarray, shape (b, NRUN)
        Per-run parameters (:data:`quadsym.campaign.vectors.RUN_PARAM_NAMES`: true plant,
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
    stop = vectors.acc_index("stop")
    state = []
    for ls, thc in zip(loop_specs, thcs):
        try:
            mismatch = fixed_mismatch(ls, run, thc)
            if mismatch:
                raise ValueError(mismatch)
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
            noise = np.zeros((B, L, vectors.NNOISE))
        for _ in range(n_segments):
            if all(st["done"] for st in state):
                break  # every run frozen: nothing left to fly
            if gens is not None:
                for j, g in enumerate(gens):
                    noise[j] = g.standard_normal((L, vectors.NNOISE))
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
    return [(np.full((b, vectors.NACC), np.nan), st["err"]) if st["err"] else (st["acc"][:b], None)
            for st in state]


def run_batch(loop_spec, thc, crit, acc0, run, noise_keys, n_segments):
    """:func:`run_draws` for one controller: returns ``(acc (b, NACC), error)``.

    Parameters
    ----------
    loop_spec : LoopSpec
        The controller's loop structure.
    thc : numpy.ndarray, shape (len(CONTROLLER_THETA_NAMES),)
        Its theta_c (CONTROLLER_THETA_NAMES order, SI units).
    crit : numpy.ndarray, shape (5,)
        The criteria vector (:func:`quadsym.campaign.sampling.criteria_vector`).
    acc0 : numpy.ndarray, shape (b, NACC)
        Initial accumulators of the b <= B runs
        (:func:`quadsym.campaign.vectors.initial_accumulator`).
    run : numpy.ndarray, shape (b, NRUN)
        Per-run parameters (:data:`quadsym.campaign.vectors.RUN_PARAM_NAMES`: true plant,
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
    return None, [(np.full((key[1] - key[0], vectors.NACC), np.nan), msg)] * n_loops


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
    thcs : sequence of numpy.ndarray, shape (len(CONTROLLER_THETA_NAMES),)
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
