"""hmmskill.measures, the graded variants, and study=measures at smoke scale."""

import os
import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from scipy.stats import spearmanr

from hmmskill.hmm import DiscreteHMM
from hmmskill.measures import (
    agreement_with_level,
    histogram_distance,
    juang_rabiner_distance,
    log_likelihood_per_symbol,
    nearest_source_accuracy,
    paired_rms,
    sample_sequences,
    symbol_histogram,
)
from hmmskill.worlds import difference as toy
from hmmskill.worlds.driving import driver_preset
from hmmskill.worlds.graded import driver_variant, simulate_delayed, toy_variant
from studies._app.registry import register
from studies._app.run import InputError, resolve

ROOT = Path(__file__).resolve().parents[1]


def one_state(p):
    """A one-state HMM emitting i.i.d. symbols with probabilities p."""
    hmm = DiscreteHMM(1, len(p), topology="ergodic")
    hmm.startprob_, hmm.transmat_ = np.ones(1), np.ones((1, 1))
    hmm.emissionprob_ = [np.asarray(p, dtype=float)[None, :]]
    return hmm


def test_juang_rabiner_of_iid_models_is_the_mean_of_the_two_kl_divergences():
    p, q = np.array([0.7, 0.2, 0.1]), np.array([0.2, 0.3, 0.5])
    a, b = one_state(p), one_state(q)
    samples_a = sample_sequences(a, 50, 100, random_state=1)
    samples_b = sample_sequences(b, 50, 100, random_state=2)
    kl = lambda x, y: float(np.sum(x * np.log(x / y)))
    expected = 0.5 * (kl(p, q) + kl(q, p))
    assert juang_rabiner_distance(a, b, samples_a, samples_b) == pytest.approx(expected,
                                                                               rel=0.05)
    assert juang_rabiner_distance(a, a, samples_a, samples_a) == 0.0
    # symmetric: swapping the models (with their own samples) gives the same number
    assert juang_rabiner_distance(b, a, samples_b, samples_a) == pytest.approx(
        juang_rabiner_distance(a, b, samples_a, samples_b), rel=1e-12)


def test_log_likelihood_per_symbol_pools_sequences():
    hmm = one_state([0.5, 0.25, 0.25])
    seqs = [np.array([0, 0, 1]), np.array([2])]
    expected = (2 * np.log(0.5) + np.log(0.25) + np.log(0.25)) / 4  # 0, 0, 1 | 2
    assert log_likelihood_per_symbol(hmm, seqs) == pytest.approx(expected, rel=1e-12)


def test_histogram_distance_against_the_definition():
    assert histogram_distance([np.array([0, 0])], [np.array([1, 1])], 2) == pytest.approx(1.0)
    assert histogram_distance([np.array([0, 1])], [np.array([1, 0, 1, 0])], 2) == 0.0
    # p = (1/2, 1/2), q = (1, 0), m = (3/4, 1/4); JSD = KL(p||m)/2 + KL(q||m)/2 (base 2)
    jsd = 0.5 * (0.5 * np.log2(0.5 / 0.75) + 0.5 * np.log2(0.5 / 0.25)) \
        + 0.5 * np.log2(1 / 0.75)
    assert histogram_distance([np.array([0, 1])], [np.array([0, 0, 0])], 2) == \
        pytest.approx(np.sqrt(jsd), rel=1e-12)
    assert symbol_histogram([np.array([2, 2, 0])], 4).tolist() == [1 / 3, 0, 2 / 3, 0]
    with pytest.raises(ValueError, match=r"symbols must lie in \[0, 2\)"):
        symbol_histogram([np.array([0, 2])], 2)


def test_paired_rms_normalizes_each_column_by_the_reference_spread():
    reference = np.c_[np.array([1.0, -1.0, 1.0, -1.0]), 100 * np.array([1.0, -1.0, 1.0, -1.0])]
    shifted = reference + np.array([0.5, 50.0])  # half a spread in each column
    assert paired_rms(shifted, reference) == pytest.approx(0.5)
    assert paired_rms(reference, reference) == 0.0
    assert paired_rms(np.r_[shifted, shifted], reference) == pytest.approx(0.5)  # shorter used
    with pytest.raises(ValueError, match="spread"):
        paired_rms(np.ones(4), np.ones(4))


def test_agreement_with_level_and_monotonicity():
    assert agreement_with_level([0, 1, 2, 3], [0.1, 0.2, 0.3, 0.4]) == (1.0, True)
    rho, monotone = agreement_with_level([0, 1, 2, 3], [0.1, 0.3, 0.2, 0.4])
    assert rho == pytest.approx(0.8) and not monotone
    assert agreement_with_level([3, 2, 1, 0], [0.4, 0.3, 0.2, 0.1]) == (1.0, True)  # sorted
    assert agreement_with_level([0, 1, 2], [0.3, 0.3, 0.5])[1] is False  # a flat step


def test_nearest_source_accuracy_by_orientation():
    scores = np.array([[0.9, 0.1], [0.2, 0.8], [0.6, 0.4]])
    assert nearest_source_accuracy(scores, [0, 1, 1], larger_is_closer=True) == \
        pytest.approx(2 / 3)
    assert nearest_source_accuracy(scores, [0, 1, 1], larger_is_closer=False) == \
        pytest.approx(1 / 3)


def test_loop_delay_moves_the_feedback_not_the_input():
    x = np.zeros(12)
    x[0] = 1.0
    a1, a2 = toy.COEFFICIENTS["system"]
    np.testing.assert_allclose(simulate_delayed((a1, a2), x), toy.simulate((a1, a2), x))
    y = simulate_delayed((a1, a2), x, delay=2)
    # y(1) = x(0) = 1; y(2) = y(3) = 0 (fed back only after 2 steps); y(4) = a1 y(1)
    np.testing.assert_allclose(y[:5], [1.0, 0.0, 0.0, a1, a2])
    for level in (1.5, -1):  # a delay of whole steps only: never cut to one silently
        with pytest.raises(ValueError, match="loop_delay level must be a whole number"):
            toy_variant("loop_delay", level, x, np.random.default_rng(0))


def test_toy_variants_at_level_zero_are_the_system_and_noise_has_its_std():
    rng = np.random.default_rng(0)
    x = toy.random_input((4, 3000), 0.01, 0.5, rng)
    y = toy.simulate(toy.COEFFICIENTS["system"], x)
    for family in ("a1_drift", "output_noise", "loop_delay"):
        np.testing.assert_array_equal(toy_variant(family, 0, x, rng), y)
    assert np.std(toy_variant("output_noise", 0.02, x, rng) - y) == pytest.approx(0.02,
                                                                                   rel=0.02)
    drift = toy_variant("a1_drift", 0.03, x, rng)
    np.testing.assert_allclose(drift, toy.simulate((0.72, 0.24), x))
    with pytest.raises(ValueError, match="unknown toy family"):
        toy_variant("gain", 1, x, rng)


def test_driver_variants_change_only_their_settings():
    stan = driver_preset("stan")
    assert driver_variant(stan, "reaction_delay", 0.0) == stan
    assert driver_variant(stan, "steering_gain", 1.0) == stan
    later = driver_variant(stan, "reaction_delay", 0.3)
    assert later == replace(stan, reaction_delay=stan.reaction_delay + 0.3)
    gain = driver_variant(stan, "steering_gain", 0.5)
    assert (gain.wheelbase, gain.understeer, gain.near_gain) == pytest.approx(
        (0.5 * stan.wheelbase, 0.5 * stan.understeer, 0.5 * stan.near_gain))
    assert replace(gain, wheelbase=stan.wheelbase, understeer=stan.understeer,
                   near_gain=stan.near_gain) == stan
    short = driver_variant(stan, "preview", 0.5)
    assert (short.far_time, short.far_min) == pytest.approx((0.8, 7.5))
    with pytest.raises(ValueError, match="unknown driver family"):
        driver_variant(stan, "mood", 1.0)


# ------------------------------------------------------------------ the study at smoke
@pytest.fixture(scope="module")
def rows(tmp_path_factory, sigma_studies_cache):
    tmp = tmp_path_factory.mktemp("measures")
    cache = sigma_studies_cache  # shared with the sensitivity tests
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.run([sys.executable, "-m", "studies", "study=measures", "scale=smoke",
                           f"hydra.run.dir={tmp / 'run'}", f"cache_dir={cache}"],
                          check=False, cwd=tmp, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    names = {p.name for p in (tmp / "run" / "figures").glob("*.png")}
    assert {"measures_toy_a1_drift.png", "measures_stan_preview.png"} <= names
    return pd.read_csv(tmp / "run" / "results.csv", keep_default_na=False).set_index("quantity")


MEASURES = ("sigma", "symmetric", "loglik", "juang_rabiner", "jensen_shannon", "rms")
SIGN = {"sigma": -1, "symmetric": -1, "loglik": -1}


def value(rows, quantity):
    return float(rows.loc[quantity, "reproduced"])


def measure(rows, family, measure_name):
    found = rows[rows.index.str.match(rf"measure/{family}/[^/]+/{measure_name}$")]
    levels = [float(q.split("/")[-2]) for q in found.index]
    return np.array(levels), found.reproduced.astype(float).to_numpy()


def test_spearman_and_monotone_rows_follow_the_measure_rows(rows):
    for family, unchanged in (("toy/a1_drift", 0), ("toy/loop_delay", 0),
                              ("stan/preview", 1), ("stan/reaction_delay", 0)):
        for m in MEASURES:
            levels, values = measure(rows, family, m)
            assert len(levels) >= 3
            oriented = SIGN.get(m, 1) * values
            order = np.argsort(np.abs(levels - unchanged))
            expected = spearmanr(np.abs(levels - unchanged), oriented).statistic
            assert float(rows.loc[f"spearman/{m}/{family}", "reproduced"]) == \
                pytest.approx(expected)
            monotone = bool(np.all(np.diff(oriented[order]) > 0))
            assert int(float(rows.loc[f"monotone/{m}/{family}", "reproduced"])) == monotone


def test_paired_rms_is_zero_for_the_unchanged_source_and_grows_with_a_drift(rows):
    levels, rms = measure(rows, "toy/a1_drift", "rms")
    assert rms[levels == 0] == 0.0
    assert np.all(np.diff(rms[np.argsort(levels)]) > 0)
    for family, unchanged in (("stan/reaction_delay", 0.0), ("stan/preview", 1.0)):
        levels, rms = measure(rows, family, "rms")
        assert rms[levels == unchanged] == 0.0 and (rms[levels != unchanged] > 0).all()
    # other motor noise on the same road: the driver is not its own run again
    assert value(rows, "compare/stan_rerun/rms") > 0
    assert value(rows, "compare/stan_rerun/sigma") != value(rows, "measure/stan/preview/1/sigma")


def test_every_family_of_a_driver_starts_from_the_same_drive(rows):
    """Level 0 is the driver unchanged on the test road, whichever setting is graded."""
    for m in ("sigma", "loglik", "jensen_shannon"):
        at_zero = [float(rows.loc[f"measure/stan/{family}/{level}/{m}", "reproduced"])
                   for family, level in (("reaction_delay", "0"), ("preview", "1"))]
        assert at_zero[0] == at_zero[1]
    assert not rows.index.str.startswith("measure/stan/steering_gain/").any()  # [] skips


def test_accuracies_are_shares_of_the_held_out_recordings(rows):
    for m in ("sigma", "symmetric", "loglik", "juang_rabiner", "jensen_shannon"):
        for family, levels, per_level in (("toy/a1_drift", 6, 3), ("stan/preview", 3, 2)):
            quantity = f"accuracy/{m}/{family}"
            named, truth = (np.array(re.findall(r"\d+", part), dtype=int) for part in
                            re.search(r"levels named \[(.*)\] of true \[(.*)\]",
                                      rows.loc[quantity, "note"]).groups())
            # every level's held-out recordings once, each named as one of the levels
            assert np.array_equal(np.sort(truth), np.repeat(np.arange(levels), per_level))
            assert named.shape == truth.shape and set(named) <= set(range(levels))
            assert value(rows, quantity) == pytest.approx(np.mean(named == truth))
    assert "accuracy/rms/toy/a1_drift" not in rows.index  # needs a paired run: not a classifier
    for m in MEASURES:
        assert f"compare/stan_model/{m}" in rows.index
        assert f"spearman/{m}/mean" in rows.index


@pytest.mark.parametrize("study, override, message", [
    ("measures", "study.driver_levels.preview=[0.9,0.8,0.7]",
     "study.driver_levels.preview must be >= 3 distinct levels, the first 1.0"),
    ("measures", "study.toy_levels.a1_drift=[0.0,0.01]", "study.toy_levels.a1_drift must be"),
    ("measures", "+study.driver_levels.mood=[0,1,2]", "study.driver_levels must be one of"),
    ("measures", "study.graded_drivers=[ayrton]", "study.graded_drivers must be a subset"),
    ("measures", "study.toy_levels.loop_delay=[0,1.5,3]",
     "study.toy_levels.loop_delay must be whole numbers of steps >= 0 (not 1.5)"),
    ("measures", "study.toy_levels.loop_delay=[0,-1,2]", "loop_delay must be whole numbers"),
    ("measures", "study.toy_levels.output_noise=[0,-0.1,0.2]",
     "study.toy_levels.output_noise must be standard deviations >= 0 (not -0.1)"),
    ("measures", "study.toy_levels.a1_drift=[0,nan,0.02]",
     "study.toy_levels.a1_drift must be finite numbers (not nan)"),
    ("measures", "study.driver_levels.reaction_delay=[0,-0.1,0.2]",
     "reaction_delay must be added seconds >= 0"),
    ("measures", "study.driver_levels.preview=[1,0.5,0]", "preview must be factors > 0"),
    ("sensitivity", "study.training_fraction_grid=[0,1]", "study.training_fraction_grid"),
    ("sensitivity", "study.toy.encoder.n_levels=1", "study.toy.encoder.n_levels must be >= 2"),
])
def test_bad_settings_fail_before_work_naming_the_key(study, override, message):
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(config_name="config", overrides=[f"study={study}", "scale=smoke",
                                                       override])
    with pytest.raises(InputError, match=re.escape(message)):
        resolve(cfg)
