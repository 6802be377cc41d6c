"""What a campaign needs in memory, estimated before anything is allocated, against what
the machine has (``MemAvailable`` of /proc/meminfo).

The main process holds, per draw, the draws (:data:`quadsym.campaign.sampling.DRAW_NAMES`,
float64) and per controller the outcome columns (15 float64, a bool, two object pointers,
the final position) plus the few N-sized temporaries of the summary and figures; loop
inputs and accumulators exist only for the batches in flight.  Each local worker process
adds its own interpreter, numpy and kernel, and CasADi where the kernel is CasADi's own
(``scalar``) or must be built (:data:`WORKER_BYTES`, an upper bound).
"""
import os

from . import vectors
from .outcomes import OUTCOME_NAMES
from .sampling import DRAW_NAMES, draw_names

#: B per draw per controller: 15 float64 outcome columns, 1 bool, 2 object pointers,
#: final_pos (3 float64), and about 12 float64 temporaries of summarize() and plot().
BYTES_PER_FLIGHT = (len(OUTCOME_NAMES) - 3) * 8 + 1 + 2 * 8 + 3 * 8 + 12 * 8
#: B per draw for the draws themselves (one float64 more with flip "reset": draw_names).
BYTES_PER_DRAW = len(DRAW_NAMES) * 8
#: B of private memory per local worker process (measured about 150 MB with the kernel loaded).
WORKER_BYTES = 250 * 2 ** 20


def estimate_bytes(spec, workers=1):
    """Bytes a campaign ``spec`` adds to this process, plus ``workers`` local worker
    processes when ``workers`` > 1 (workers = 1 flies in this process).

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (its N, controllers and flip pattern set the size).
    workers : int
        Local worker processes (1: the campaign flies in this process).

    Returns
    -------
    int
        Estimated bytes (B).
    """
    n = int(spec.n)
    per_draw = _per_draw(spec)
    return n * per_draw + (workers * WORKER_BYTES if workers > 1 else 0)


def _per_draw(spec):
    return len(draw_names(spec)) * 8 + len(spec.controllers) * BYTES_PER_FLIGHT


def available_bytes(meminfo="/proc/meminfo"):
    """``MemAvailable`` of ``meminfo`` in bytes, or None where the file or the field is missing.

    Parameters
    ----------
    meminfo : str or path
        A file in the format of /proc/meminfo.

    Returns
    -------
    int or None
        Available memory (B), or None if it cannot be read.
    """
    try:
        with open(meminfo) as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def _gb(b):
    return f"{b / 1e9:.3g} GB"


#: B per row of runs.csv, an upper bound (about 310 measured).
CSV_BYTES_PER_ROW = 400
#: B per batch of the journal's record framing and .npz headers (about 600 measured).
JOURNAL_BYTES_PER_BATCH = 1024
#: B of summary.json, summary.md, the manifest and the two figures (about 80 KB measured).
FIXED_OUTPUT_BYTES = 400 * 1024


def disk_bytes(spec):
    """Bytes a campaign writes beside and into its ``--out-dir``: runs.csv (one row per
    draw and controller), the summary and figures, and the journal of the batches
    (:mod:`quadsym.campaign.journal`: the draws and every controller's accumulators as
    float64), which exists until the output set is in place.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign (N, controllers, batch).

    Returns
    -------
    int
        Estimated bytes (B).
    """
    n, c = int(spec.n), len(spec.controllers)
    journal = n * 8 * (len(draw_names(spec)) + c * vectors.NACC) + \
        -(-n // spec.batch) * JOURNAL_BYTES_PER_BATCH
    return n * c * CSV_BYTES_PER_ROW + journal + FIXED_OUTPUT_BYTES


def check_fits(spec, workers=1, meminfo="/proc/meminfo"):
    """Raise :class:`quadsym.campaign.spec.CampaignError` (one line) when the estimate
    exceeds what the machine has available; return the estimate in bytes otherwise.

    Parameters
    ----------
    spec : CampaignSpec
        The campaign to check.
    workers : int
        Local worker processes (1: the campaign flies in this process).
    meminfo : str or path
        Where ``MemAvailable`` is read (no check when it cannot be read).

    Returns
    -------
    int
        The estimate of :func:`estimate_bytes` (B).

    Raises
    ------
    quadsym.campaign.spec.CampaignError
        The estimate exceeds the available memory (the message says how many draws fit).
    """
    from .spec import CampaignError
    need = estimate_bytes(spec, workers)
    have = available_bytes(meminfo)
    if have is not None and workers > 1 and workers * WORKER_BYTES > have:
        raise CampaignError(f"--workers {workers}: {workers} worker processes need about "
                            f"{_gb(workers * WORKER_BYTES)} of memory ({_gb(WORKER_BYTES)} each) "
                            f"and the machine has {_gb(have)} available (MemAvailable); at most "
                            f"about {have // WORKER_BYTES} workers fit (this machine has "
                            f"{os.cpu_count() or 1} CPUs)")
    if have is not None and need > have:
        per = _per_draw(spec)
        fit = max(0, (have - (workers * WORKER_BYTES if workers > 1 else 0)) // per)
        raise CampaignError(f"-n {spec.n}: the campaign needs about {_gb(need)} of memory and the "
                            f"machine has {_gb(have)} available (MemAvailable); at most about "
                            f"{fit:,} draws fit, or split the campaign by seed")
    return need
