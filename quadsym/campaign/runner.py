"""The batch runner: flies a campaign's draws, batch by batch, on a backend.

A task (:func:`quadsym.campaign.batches.fly_batch`) is one batch of up to ``spec.batch`` draws, sampled by the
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

from .backends import LocalBackend
from .batches import batch_keys, tasks
from .outcomes import classify
from .progress import Progress
from .sampling import draw_names, sample_draws
from .spec import CampaignError, CampaignSpec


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
