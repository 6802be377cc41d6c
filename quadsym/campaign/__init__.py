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
``loop_spec``      the loop's structure (what changes its compiled code), without CasADi
``kernel``         the SIMD batch kernel (4 or 8 runs per instruction) of that loop
``batches``        one task: a batch of draws sampled and flown (what a worker runs)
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
from ..lazy import lazy_exports

#: Public name -> the module of this package that defines it.  The names load on first use
#: (PEP 562), so that ``quadsym campaign --help`` (:mod:`quadsym.campaign.command`) imports
#: neither numpy nor CasADi.
_EXPORTS = {"DaskBackend": "backends", "LocalBackend": "backends",
            "FAILURE_CLASSES": "outcomes", "OUTCOME_NAMES": "outcomes", "classify": "outcomes",
            "write_outputs": "report", "CampaignResult": "runner", "run_campaign": "runner",
            "DRAW_NAMES": "sampling", "sample_draws": "sampling",
            "KNOBS": "spec", "CampaignError": "spec", "CampaignSpec": "spec", "Criteria": "spec",
            "parse_knobs": "spec", "newcombe_paired": "statistics", "summarize": "statistics",
            "wilson": "statistics"}
__all__ = sorted(_EXPORTS)

__getattr__ = lazy_exports(__name__, _EXPORTS)
