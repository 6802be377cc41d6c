"""The one home of every command and study default (and limit) that is not a parameter of the loop.

The loop's parameters (vehicle, gains, controller configuration, scenario) have their home
in the dataclasses of :mod:`quadsym.params`; the settings of a command or a study (a
random seed, how long a study flies, a settling band, ...) have theirs here.  Every
signature and every flag reads these names, and ``tests/test_defaults.py`` fails on a
literal default retyped anywhere in the tree.  This module imports nothing, so the command
line's help can read it without numpy or CasADi.
"""

#: Seed of every random draw a command or study makes unless told otherwise.
SEED = 0

#: s: how long a study flies the section 4 scenario (the Lyapunov checks' flights, the
#: campaign, the precision scan): section 4's own 20 s (the last step is at 10 s).
STUDY_DURATION_S = 20.0

#: s: how long ``linearize`` flies the scenario when it measures the FT Jacobian's growth.
LINEARIZE_DURATION_S = 10.0

#: s: how long each Lemma 2 run of ``lyapunov`` flies.
LEMMA2_DURATION_S = 10.0

#: Relative band of ``reproduce``'s secondary settling table: a fraction of each step.
RELATIVE_BAND = 0.02

#: Largest run simulate() and a campaign accept (duration x rate samples; a flight's states,
#: commands and diagnostics take about 900 bytes a sample).
MAX_SAMPLES = 5_000_000

#: s: with a Dask scheduler, how long a campaign waits while the scheduler has no worker.
WORKER_TIMEOUT_S = 60.0
