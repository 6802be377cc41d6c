"""Loop inputs built in as constants (LoopSpec.fixed): which entries a campaign fixes, that
the specialised loop flies the same bits as the general one in CasADi's VM, and that a run
whose inputs break a fixed value is refused, not flown."""
from dataclasses import replace

import numpy as np
import pytest

from quadsym.campaign import batches, loop, loop_spec, sampling, spec as specs, vectors
from quadsym.params import Vehicle
from quadsym.theta import CONTROLLER_THETA_NAMES

PRODUCTS = ("Jxy", "Jxz", "Jyz", "Jixy", "Jixz", "Jiyz")
EFF = ("eff_1", "eff_2", "eff_3", "eff_4")


def _names(fixed, which):
    return {n: v for w, n, v in fixed if w == which}


def test_the_paper_campaign_fixes_products_arm_effectiveness_and_theta_c_zeros_and_ones():
    spec = specs.CampaignSpec(n=4, knobs=specs.parse_knobs(["mass=0.1,inertia=0.2"]))
    fixed = spec.fixed_entries("ft")
    run = _names(fixed, "run")
    assert run == {**{n: 0.0 for n in PRODUCTS}, "arm_cos": 1.0, "arm_sin": 0.0, **{n: 1.0 for n in EFF}}
    thc = spec.theta_c("ft")
    want = {n: float(v) for n, v in zip(CONTROLLER_THETA_NAMES, thc) if v in (0.0, 1.0)}
    assert _names(fixed, "theta_c") == want and {"psi_d", "Jxy", "omega_min"} <= set(want)
    assert spec.loop_spec("ft").fixed == fixed


def test_what_a_campaign_can_change_is_never_fixed():
    loe = specs.CampaignSpec(n=4, knobs=specs.parse_knobs(["loe=0.1"]))
    assert not set(EFF) & set(_names(loe.fixed_entries("pd"), "run"))
    J = ((0.0049, 1e-4, 0.0), (1e-4, 0.0049, 0.0), (0.0, 0.0, 0.0088))
    tilted = specs.CampaignSpec(n=4, vehicle=Vehicle(J=J, frame="x"))
    run = _names(tilted.fixed_entries("pd"), "run")
    assert not set(PRODUCTS) & set(run) and "arm_cos" not in run and "arm_sin" not in run
    plain = specs.CampaignSpec(n=3)
    draws = sampling.sample_draws(plain)
    draws["loe"][1] = 0.2
    assert not set(EFF) & set(_names(plain.fixed_entries("ft", draws), "run"))
    assert set(EFF) <= set(_names(plain.fixed_entries("ft", sampling.sample_draws(plain)), "run"))


@pytest.mark.parametrize("controller", ["ft", "pd"])
def test_the_specialised_step_flies_the_general_steps_bits(controller):
    """In CasADi's VM (no fast-math) x*1, x+0 and x*0 dropped change no finite value."""
    spec = specs.CampaignSpec(n=3, seed=2, duration=3.0,
                              knobs=specs.parse_knobs(["mass=0.1,inertia=0.2,attitude=40,position=0.5"]))
    draws = sampling.sample_draws(spec)
    acc0, run = sampling.run_vectors(spec, draws)
    thc, crit = spec.theta_c(controller), sampling.criteria_vector(spec)
    fixed = spec.loop_spec(controller)
    general = replace(fixed, fixed=())
    assert fixed.fixed and fixed.key() != general.key()
    n = spec.n_samples
    assert (loop.campaign_step(fixed).n_instructions()
            < loop.campaign_step(general).n_instructions() - 50)
    for i in range(3):
        a = [np.array(x) for x in loop.trajectory_function(fixed, n)(acc0[i], run[i], thc, crit)]
        b = [np.array(x) for x in loop.trajectory_function(general, n)(acc0[i], run[i], thc, crit)]
        for x, y in zip(a, b):
            assert np.array_equal(x, y)


def test_a_run_that_breaks_a_fixed_value_is_refused_and_recorded():
    spec = specs.CampaignSpec(n=2, duration=3.0, segment=100, kernel="scalar")
    ls = spec.loop_spec("pd")
    acc0, run = sampling.run_vectors(spec, sampling.sample_draws(spec))
    thc, crit = spec.theta_c("pd"), sampling.criteria_vector(spec)
    assert loop_spec.fixed_mismatch(ls, run, thc) is None
    bad = run.copy()
    bad[1, vectors.RUN_PARAM_NAMES.index("eff_3")] = 0.5
    msg = loop_spec.fixed_mismatch(ls, bad, thc)
    assert msg.startswith("run eff_3 = 0.5 but the compiled loop has it fixed at 1.0")
    (acc, err), = batches.run_draws([ls], [thc], crit, acc0, bad, [(0, 0), (0, 1)], 1)
    assert err == "ValueError: " + msg and np.isnan(acc).all()
    thc_bad = thc.copy()
    thc_bad[CONTROLLER_THETA_NAMES.index("psi_d")] = 0.1
    assert loop_spec.fixed_mismatch(ls, run, thc_bad).startswith("theta_c psi_d = 0.1")


@pytest.mark.parametrize("entry", [("run", "Jxy", 0.5), ("plant", "Jxy", 0.0), ("run", "nope", 0.0), ("run", "m")])
def test_loop_spec_rejects_a_bad_fixed_entry(entry):
    ls = specs.CampaignSpec(n=1).loop_spec("pd")
    with pytest.raises(ValueError, match=r"LoopSpec.fixed entry .* must be \(input, name, value\)"):
        replace(ls, fixed=(entry,))


def test_loop_spec_fixed_must_be_a_tuple():
    ls = specs.CampaignSpec(n=1).loop_spec("pd")
    with pytest.raises(ValueError, match=r"LoopSpec.fixed = \[.*\] must be a tuple"):
        replace(ls, fixed=list(ls.fixed))
