"""Monte Carlo robustness campaigns: FT vs PD over uncertainty, faults and disturbances.

A campaign draws N runs from a seeded distribution (:data:`spec.KNOBS`), flies each draw
with the finite-time controller (16), (32) and with the PD baseline of Remark 3 (paired:
the same draw and the same sensor-noise sequence), and classifies every flight.

=================  ======================================================================
module             concept
=================  ======================================================================
``spec``           knobs, criteria and :class:`CampaignSpec`
``sampling``       the seeded draws and the loop's per-run inputs built from them
``loop``           quadsym.closed_loop with the fault knobs fed per run, and in-loop metrics
``kernel``         the SIMD batch kernel (4 or 8 runs per instruction) of that loop
``runner``         the batch runner :func:`run_campaign` and :class:`CampaignResult`
``backends``       where batches run: :class:`LocalBackend`, :class:`DaskBackend`
``outcomes``       convergence and failure classes of each flight
``statistics``     Wilson / Newcombe intervals, paired comparisons, the JSON summary
``report``         runs.csv, summary.json, summary.md, figures (:func:`write_outputs`)
``memory``         the memory a campaign needs, checked before it starts
``progress``       the progress line on stderr
``command``        ``quadsym campaign`` (entry point of ``quadsym.commands``)
``bench``          the speed benchmark (``python -m quadsym.campaign.bench``)
=================  ======================================================================
"""
from .backends import DaskBackend, LocalBackend
from .outcomes import FAILURE_CLASSES, OUTCOME_NAMES, classify
from .report import write_outputs
from .runner import CampaignResult, run_campaign
from .sampling import DRAW_NAMES, sample_draws
from .spec import KNOBS, CampaignError, CampaignSpec, Criteria, parse_knobs
from .statistics import newcombe_paired, summarize, wilson

__all__ = ["CampaignError", "CampaignResult", "CampaignSpec", "Criteria", "DRAW_NAMES",
           "DaskBackend", "FAILURE_CLASSES", "KNOBS", "LocalBackend", "OUTCOME_NAMES",
           "classify", "newcombe_paired", "parse_knobs", "run_campaign", "sample_draws",
           "summarize", "wilson", "write_outputs"]
