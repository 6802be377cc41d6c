"""The settings of the analysis commands, one dataclass each (:mod:`quadsym.settings`).

:class:`LyapunovSettings` (``quadsym lyapunov``) and :class:`LinearizeSettings`
(``quadsym linearize``) are the one home of those commands' sample sizes, boxes and
durations: their flags are made from the fields (:func:`quadsym.flags.add_settings_flags`),
the runners take them whole, and the output manifests record them.  This module imports
neither numpy nor CasADi, so ``quadsym lyapunov --help`` builds its flags from it.
"""
from dataclasses import dataclass

from quadsym.defaults import LEMMA2_DURATION_S, LINEARIZE_DURATION_S, SEED, STUDY_DURATION_S
from quadsym.params import ControllerConfig, Gains
from quadsym.settings import check, setting

#: Lemma 2 gain sets: (label, beta_1, beta_2, r); the first is the paper's (quadsym.Gains).
LEMMA2_GAINS = (
    ("paper", Gains.beta_1, Gains.beta_2, Gains.r),
    ("beta_2=10", Gains.beta_1, 10.0, Gains.r),
    ("r=-0.1", Gains.beta_1, Gains.beta_2, -0.1),
    ("proof-consistent beta_1=2, beta_2=50", 2.0, 50.0, Gains.r),
)


@dataclass(frozen=True)
class LyapunovSettings:
    """Sample sizes, boxes and run lengths of ``quadsym lyapunov``'s sampled checks.

    Parameters
    ----------
    samples : int
        Sampled states per domain (attitude sphere x box, attitude local, position box),
        >= 10 (flag ``--states-per-domain``).
    seed : int
        Seed of numpy's default_rng, >= 0.
    omega_box : float
        Half-width of the sampled Omega_e box, rad/s.
    e_box, de_box : float
        Half-widths of the position-error box, m and m/s.
    local_eps : float
        Radius of ``|e_v|`` of the near-equilibrium samples, in (0, 1).
    starts : int
        IPOPT starts per inequality (half from the worst sampled states, half random).
    duration : float
        Seconds of the closed-loop run whose states are checked.
    rate_hz : float
        Controller rate of the simulations, Hz (the command takes it from the parameters).
    lemma2_duration : float
        Seconds of each Lemma 2 simulation.
    settle_threshold : float
        V2 level (dimensionless) below which a run counts as settled.
    lemma2_gains : tuple of (label, beta_1, beta_2, r)
        Gain sets for Lemma 2 (finite-time controller only).

    Raises
    ------
    quadsym.ParameterError
        A field breaks its rule (the message names it, its value and the rule).
    """
    samples: int = setting(200_000, "sampled states per domain (attitude sphere x box, "
                           "attitude local, position box)", rule="integer >= 10",
                           flag="--states-per-domain", old_flags=("--samples",))
    seed: int = setting(SEED, "seed of the random samples", rule="integer >= 0", cli=False)
    omega_box: float = setting(5.0, "half-width of the sampled Omega_e box", "rad/s", "> 0")
    e_box: float = setting(5.0, "half-width of the sampled position-error box", "m", "> 0",
                           cli=False)
    de_box: float = setting(5.0, "half-width of the sampled velocity-error box", "m/s", "> 0",
                            cli=False)
    local_eps: float = setting(1e-3, "|e_v| radius of the near-equilibrium samples",
                               "dimensionless", "in (0, 1)")
    starts: int = setting(20, "IPOPT starts per inequality", rule="integer >= 0")
    duration: float = setting(STUDY_DURATION_S, "simulated time of the run whose states are "
                              "checked", "s", "> 0")
    rate_hz: float = setting(ControllerConfig.rate_hz, "controller rate of the simulations",
                             "Hz", "> 0", cli=False)
    lemma2_duration: float = setting(LEMMA2_DURATION_S, "simulated time of each Lemma 2 run",
                                     "s", "> 0")
    settle_threshold: float = setting(1e-6, "V2 level below which a run counts as settled",
                                      "dimensionless", "> 0", cli=False)
    lemma2_gains: tuple = setting(LEMMA2_GAINS, "Lemma 2 gain sets (label, beta_1, beta_2, r)",
                                  cli=False)

    def __post_init__(self):
        check(self)


@dataclass(frozen=True)
class LinearizeSettings:
    """The runs and operating points of ``quadsym linearize``.

    Parameters
    ----------
    operating_points : int
        Operating points along the trajectory for the FT linearization, >= 2 (flag
        ``--operating-points``).
    step : float
        Size of the position step for the linear-vs-nonlinear comparison, m, in (0, 1]
        (inside ``|e| <= 1``, where sat is linear).
    duration : float
        Simulated time of each run, s.

    Raises
    ------
    quadsym.ParameterError
        A field breaks its rule.
    """
    operating_points: int = setting(200, "operating points along the trajectory for the FT "
                                    "linearization", rule="integer >= 2",
                                    old_flags=("--samples",))
    step: float = setting(0.2, "size of the position step for the linear-vs-nonlinear "
                          "comparison", "m", "> 0")
    duration: float = setting(LINEARIZE_DURATION_S, "simulated time of each run", "s", "> 0")

    def __post_init__(self):
        check(self)
