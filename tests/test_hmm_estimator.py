"""DiscreteHMM and SymbolEncoder as scikit-learn estimators, and hmmlearn's conventions
(issue 13): clone, get/set_params, (X, lengths), posteriors, Viterbi, restarts, frozen
parameters, convergence, information criteria. hmmlearn is the reference."""

import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

from hmmskill import (
    DiscreteHMM,
    SymbolEncoder,
    stochastic_similarity,
    symmetric_similarity,
)
from hmmskill.topology import random_stochastic

hmmlearn_hmm = pytest.importorskip("hmmlearn.hmm")
sklearn_base = pytest.importorskip("sklearn.base")


def data(seed=0, n=8, M=6, streams=1):
    """Sequences from a known 3-state model, so that fits have something to find."""
    rng = np.random.default_rng(seed)
    truth = DiscreteHMM(3, [M] * streams if streams > 1 else M, "ergodic", random_state=rng)
    truth.initialize()
    truth.emissionprob_ = [rng.dirichlet(np.full(M, 0.3), size=3) for _ in range(streams)]
    return [truth.sample(int(rng.integers(20, 60)), random_state=rng)[0] for _ in range(n)]


def reference(model: DiscreteHMM, **kwargs):
    """hmmlearn's CategoricalHMM holding the same parameters (PITFALLS: init_params="")."""
    ref = hmmlearn_hmm.CategoricalHMM(model.n_states, n_features=model.alphabet_sizes[0],
                                      init_params="", **kwargs)
    ref.startprob_, ref.transmat_ = model.startprob_.copy(), model.transmat_.copy()
    ref.emissionprob_ = model.emissionprob_[0].copy()
    return ref


def joined(seqs):
    return np.concatenate(seqs)[:, None], [len(s) for s in seqs]


# ---------------------------------------------------------------- the estimator contract
ESTIMATORS = [
    DiscreteHMM(4, [5, 3], topology="ergodic", n_iter=7, tol=None, floor=1e-3,
                random_state=3, params="te", init_params="t", n_init=2, verbose=True),
    SymbolEncoder(window=8, hop=2, spectrum="power", layout="streams", n_levels=4,
                  random_state=1),
]


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=lambda e: type(e).__name__)
def test_clone_and_params_round_trip(estimator):
    params = estimator.get_params()
    twin = sklearn_base.clone(estimator)
    assert type(twin) is type(estimator) and twin is not estimator
    assert twin.get_params() == params
    assert twin.set_params(**params) is twin and twin.get_params() == params
    key = next(iter(params))
    with pytest.raises(ValueError, match=f"invalid parameter 'nope' for {type(twin).__name__}"):
        twin.set_params(nope=1)
    assert twin.get_params()[key] == params[key]
    assert repr(estimator).startswith(f"{type(estimator).__name__}(")


def test_set_params_takes_effect_and_fit_checks_it():
    seqs = data()
    model = DiscreteHMM(3, 6, random_state=0)
    model.set_params(n_iter=2, tol=None)
    assert model.fit(seqs).n_iter_ == 2
    model.set_params(n_iter=0)  # set_params does not check; fit does
    with pytest.raises(ValueError, match="n_iter must be an int >= 1, got 0"):
        model.fit(seqs)
    encoder = SymbolEncoder(window=8, n_levels=4).set_params(n_levels=1)
    with pytest.raises(ValueError, match="n_levels must be an integer >= 2"):
        encoder.fit([np.random.default_rng(0).standard_normal((64, 1))])


def test_fit_returns_self_keeps_settings_and_learns_only_underscored_attributes():
    seqs = data()
    model = DiscreteHMM(3, 6, random_state=0)
    before = dict(vars(model))
    assert model.fit(seqs) is model
    assert model.get_params() == {k: before[k] for k in model.get_params()}
    learned = set(vars(model)) - set(before)
    assert learned == {"n_symbols_", "startprob_", "transmat_", "emissionprob_", "monitor_",
                       "history_", "n_iter_", "converged_"}
    trajectories = [np.random.default_rng(i).standard_normal((80, 2)) for i in range(3)]
    encoder = SymbolEncoder(window=8, n_levels=4, random_state=0)
    before = set(vars(encoder))
    assert encoder.fit(trajectories) is encoder
    assert all(name.endswith("_") for name in set(vars(encoder)) - before)


def test_fit_is_idempotent_and_survives_pickling():
    seqs = data()
    a = DiscreteHMM(3, 6, random_state=5, n_init=2).fit(seqs)
    b = pickle.loads(pickle.dumps(a))
    np.testing.assert_array_equal(a.score_many(seqs), b.score_many(seqs))
    again = a.fit(seqs)
    np.testing.assert_array_equal(again.transmat_, b.transmat_)
    np.testing.assert_array_equal(again.history_, b.history_)


def test_unfitted_estimators_say_so():
    """Before fit: an error that names what is missing, and that scikit-learn's tools
    recognise as its NotFittedError (also a RuntimeError, as it was before)."""
    from sklearn.exceptions import NotFittedError

    with pytest.raises(NotFittedError, match=r"startprob_ is not set: call fit\(\)"):
        DiscreteHMM(3, 6).score(np.array([0, 1]))
    with pytest.raises(RuntimeError, match="not fitted"):
        SymbolEncoder().encode(np.zeros((20, 1)))
    with pytest.raises(NotFittedError, match="n_symbols is not known yet: give it, or fit"):
        DiscreteHMM(3).initialize()


# sklearn's common checks (sklearn.utils.estimator_checks) that apply to an estimator of
# sequences: these take no data.
APPLICABLE = [
    "check_estimator_cloneable",
    "check_estimator_repr",
    "check_no_attributes_set_in_init",
    "check_get_params_invariance",
    "check_set_params",
    "check_parameters_default_constructible",
    "check_mixin_order",
    "check_estimator_tags_renamed",
    "check_valid_tag_types",
    "check_estimators_unfitted",
    "check_transformers_unfitted",
]
# Those that cannot apply, and why. Every other check feeds fit a float feature matrix
# (make_blobs or a regression set) and compares predictions with targets: our fit takes
# integer symbol sequences (the HMM) or a list of trajectories (the encoder), and has no
# targets; what those checks mean is tested above with sequences instead (fit returns
# self, settings unchanged by fit, idempotent fit, pickling, unfitted errors).
INAPPLICABLE = {
    "check_do_not_raise_errors_in_init_or_set_params":
        "settings are also checked in the constructor, on purpose: a study's config "
        "builds the estimator to fail before any work (issue 14); fit checks again",
    "check_fit_score_takes_y": "float feature data (fit and score take y=None in the "
        "second place, as pipelines pass it: hmmlearn's lengths)",
    "check_estimators_overwrite_params": "float feature data; see "
        "test_fit_returns_self_keeps_settings_and_learns_only_underscored_attributes",
    "check_dont_overwrite_parameters": "float feature data; see the same test",
    "check_estimators_fit_returns_self": "float feature data; see the same test",
    "check_readonly_memmap_input": "float feature data",
    "check_n_features_in_after_fitting": "no n_features_in_: sequences have n_streams, "
        "trajectories n_dims_",
    "check_positive_only_tag_during_fit": "float feature data",
    "check_fit_idempotent": "float feature data; see "
        "test_fit_is_idempotent_and_survives_pickling",
    "check_estimators_pickle": "float feature data; see the same test",
    "check_estimators_dtypes": "float feature data",
    "check_estimators_nan_inf": "float feature data; NaN symbols are tested in test_hmm",
    "check_estimators_empty_data_messages": "float feature data; empty sets are tested "
        "in test_library_errors",
    "check_complex_data": "float feature data; complex trajectories are tested in "
        "test_library_errors",
}


@pytest.mark.parametrize("estimator", ESTIMATORS, ids=lambda e: type(e).__name__)
@pytest.mark.parametrize("check", APPLICABLE)
def test_sklearn_common_checks_that_apply(estimator, check):
    from sklearn.utils import estimator_checks

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a check's warning is a failure here
        getattr(estimator_checks, check)(type(estimator).__name__, estimator)


def test_inapplicable_sklearn_checks_exist_and_fail_for_their_reason():
    from sklearn.utils import estimator_checks

    missing = [name for name in [*APPLICABLE, *INAPPLICABLE] if not hasattr(estimator_checks, name)]
    assert not missing, f"renamed in this scikit-learn: {missing}"
    with pytest.raises(ValueError, match="n_states must be a positive int"):
        estimator_checks.check_do_not_raise_errors_in_init_or_set_params(
            "DiscreteHMM", ESTIMATORS[0])


def test_n_symbols_is_inferred_from_the_training_sequences():
    """Without n_symbols, fit takes each stream's largest symbol plus one (hmmlearn's
    rule); the model then equals one given that alphabet, and the floor is checked
    against the inferred size."""
    seqs = data(4, M=6)
    top = max(int(s.max()) for s in seqs) + 1
    inferred = DiscreteHMM(3, random_state=1).fit(seqs)
    given = DiscreteHMM(3, top, random_state=1).fit(seqs)
    assert inferred.n_symbols_ == top and given.n_symbols_ == top
    assert inferred.n_symbols is None  # the setting is left as given
    np.testing.assert_array_equal(inferred.emissionprob_[0], given.emissionprob_[0])
    two = data(5, M=4, streams=2)
    tops = [max(int(s[:, r].max()) for s in two) + 1 for r in range(2)]
    assert DiscreteHMM(3, random_state=0).fit(two).n_symbols_ == tops
    with pytest.raises(ValueError, match=r"floor must be in \[0, 1/4 = 0.25\)"):
        DiscreteHMM(3, floor=0.3).fit([np.array([0, 1, 2, 3, 3])])
    with pytest.raises(ValueError, match="X: sequence 1 must hold integer symbols"):
        DiscreteHMM(3).fit([np.array([0, 1]), np.array([0.5, 1.0])])


def test_decode_is_hmmlearns_and_the_sum_of_the_viterbi_paths():
    seqs = data(6)
    model = DiscreteHMM(3, 6, "ergodic", random_state=0).fit(seqs)
    X, lengths = joined(seqs)
    logprob, states = model.decode(X, lengths)
    paths = [model.viterbi(s) for s in seqs]
    assert logprob == pytest.approx(sum(p for p, _ in paths), rel=1e-12)
    np.testing.assert_array_equal(states, np.concatenate([q for _, q in paths]))
    np.testing.assert_array_equal(model.predict(seqs), states)
    ref_logprob, ref_states = reference(model).decode(X, lengths)
    assert logprob == pytest.approx(ref_logprob, rel=1e-10)
    np.testing.assert_array_equal(states, ref_states)


def test_the_encoder_transforms_a_batch_and_refuses_one_array():
    """transform takes a list, as a transformer takes a batch; one (t, d) array is
    refused (read as a batch of its rows it would be t trajectories of d samples)."""
    rng = np.random.default_rng(0)
    trajectories = [rng.standard_normal((80, 2)) for _ in range(3)]
    encoder = SymbolEncoder(window=8, n_levels=4, random_state=0)
    symbols = encoder.fit_transform(trajectories)
    for mine, again, one in zip(symbols, encoder.transform(trajectories), trajectories):
        np.testing.assert_array_equal(mine, again)
        np.testing.assert_array_equal(mine, encoder.encode(one))
    with pytest.raises(TypeError, match=r"got ndarray; wrap a single trajectory in a list"):
        encoder.transform(trajectories[0])
    assert repr(encoder) == "SymbolEncoder(window=8, n_levels=4, random_state=0)"


def pipeline_data(seed=0, n=9):
    """Noisy sine trajectories of random phase: a smooth style to encode and model."""
    rng = np.random.default_rng(seed)
    t = np.arange(400) / 50
    return [np.sin(2 * np.pi * 0.5 * t + p)[:, None] + 0.1 * rng.standard_normal((400, 1))
            for p in rng.uniform(0, 2 * np.pi, n)]


def test_a_pipeline_of_encoder_and_hmm_fits_and_scores_as_the_two_steps_do():
    from sklearn.model_selection import KFold, cross_val_score
    from sklearn.pipeline import make_pipeline

    X = pipeline_data()
    pipe = make_pipeline(SymbolEncoder(n_levels=8, random_state=0),
                         DiscreteHMM(3, random_state=0)).fit(X)
    encoder = SymbolEncoder(n_levels=8, random_state=0).fit(X)
    hmm = DiscreteHMM(3, random_state=0).fit(encoder.transform(X))
    assert pipe.score(X) == pytest.approx(hmm.score(encoder.transform(X)), rel=1e-12)
    assert pipe[-1].n_symbols_ == encoder.n_symbols_ == 8
    scores = cross_val_score(pipe, X, cv=KFold(3))
    assert scores.shape == (3,) and np.isfinite(scores).all() and (scores < 0).all()


def doc_block(document: str, marker: str) -> str:
    """The Python block of ``document`` (README.md, docs/library.md) holding ``marker``."""
    text = (Path(__file__).resolve().parents[1] / document).read_text()
    blocks = [b.split("```")[0] for b in text.split("```python\n")[1:]]
    found = [b for b in blocks if marker in b]
    assert len(found) == 1, f"one {document} block with {marker!r}, found {len(found)}"
    return found[0]


def test_the_readmes_library_snippet_runs():
    """The README's snippet as written: trajectories of the source's style score a higher
    sigma than noise does, both in (0, 1] (64 levels for 300 symbols overfit)."""
    sigmas = {}
    for name, other in (("same style", pipeline_data(5, n=6)),
                        ("noise", list(np.random.default_rng(2).standard_normal((6, 400, 1))))):
        namespace = {"source_trajectories": pipeline_data(1, n=6), "model_trajectories": other}
        exec(doc_block("README.md", "stochastic_similarity(hmm"), namespace)
        assert namespace["hmm"].n_symbols_ == namespace["encoder"].n_symbols_ == 64
        sigmas[name] = namespace["sigma"]
    assert 0 < sigmas["noise"] < sigmas["same style"] <= 1


def test_the_library_docs_grid_search_runs():
    """docs/library.md's example, run as written on trajectories of its ``trajectories``."""
    namespace = {"trajectories": pipeline_data(1, n=6)}
    exec(doc_block("docs/library.md", "GridSearchCV"), namespace)
    search = namespace["search"]
    assert set(search.best_params_) == {"symbolencoder__n_levels", "discretehmm__n_states"}
    assert len(search.cv_results_["params"]) == 4
    assert np.isfinite(search.cv_results_["mean_test_score"]).all()


def test_top_level_exports_and_no_name_shadows_a_submodule():
    """Every public submodule is reachable by its dotted name as the module (no function
    of the same name replaces it on its package), and is usable: the similarity module's
    own functions after ``import hmmskill.similarity``."""
    import importlib
    import pkgutil
    import sys

    import hmmskill.similarity

    import hmmskill.two_sample

    assert set(hmmskill.__all__) == {"DiscreteHMM", "StreamEncoder", "SymbolEncoder",
                                     "similarity_test", "stochastic_similarity",
                                     "symmetric_similarity"}
    assert hmmskill.similarity_test is hmmskill.two_sample.similarity_test
    assert stochastic_similarity is hmmskill.similarity.stochastic_similarity
    assert symmetric_similarity is hmmskill.similarity.symmetric_similarity
    seqs = data()
    model = DiscreteHMM(3, 6, random_state=0).fit(seqs)
    assert hmmskill.similarity.normalized_probability(model, seqs) > 0
    public = [m.name for m in pkgutil.walk_packages(hmmskill.__path__, "hmmskill.")
              if not any(part.startswith("_") for part in m.name.split("."))]
    assert {"hmmskill.similarity", "hmmskill.encoding", "hmmskill.hmm",
            "hmmskill.worlds.driving"} <= set(public)
    for name in public:
        module = importlib.import_module(name)
        parent, _, child = name.rpartition(".")
        assert getattr(sys.modules[parent], child) is module, name


# ---------------------------------------------------------------- hmmlearn's conventions
def test_hmmlearn_layout_equals_the_list_of_sequences():
    seqs = data(1)
    X, lengths = joined(seqs)
    a = DiscreteHMM(3, 6, random_state=2).fit(seqs)
    b = DiscreteHMM(3, 6, random_state=2).fit(X, lengths)
    c = DiscreteHMM(3, 6, random_state=2).fit(X[:, 0], np.array(lengths))
    for other in (b, c):
        np.testing.assert_array_equal(a.transmat_, other.transmat_)
        np.testing.assert_array_equal(a.history_, other.history_)
    np.testing.assert_allclose(a.score_many(X, lengths), a.score_many(seqs), rtol=1e-14)
    assert a.score(X, lengths) == pytest.approx(a.score_many(seqs).sum(), rel=1e-14)
    assert a.score(X) == pytest.approx(a.score(X[:, 0]), rel=1e-14)  # one sequence
    multi = data(2, streams=2)
    X2, lengths2 = np.concatenate(multi), [len(s) for s in multi]
    m = DiscreteHMM(3, [6, 6], random_state=0).fit(X2, lengths2)
    np.testing.assert_array_equal(
        m.transmat_, DiscreteHMM(3, [6, 6], random_state=0).fit(multi).transmat_)


@pytest.mark.parametrize("lengths, message", [
    ([10, 10], r"lengths sum to 20, but X has \d+ samples"),
    ([0, 5], "lengths must be a non-empty list of ints >= 1"),
    ([], "lengths must be a non-empty list of ints >= 1"),
    ([2.5], "lengths must be a non-empty list of ints >= 1"),
])
def test_bad_lengths_are_named(lengths, message):
    X, _ = joined(data())
    with pytest.raises(ValueError, match=message):
        DiscreteHMM(3, 6).fit(X, lengths)


@pytest.mark.parametrize("topology", ["ergodic", "bakis"])
def test_posteriors_and_viterbi_equal_hmmlearn(topology):
    seqs = data(3)
    model = DiscreteHMM(4, 6, topology, random_state=1, n_iter=5).fit(seqs)
    X, lengths = joined(seqs)
    ref = reference(model)
    logp, posteriors = model.score_samples(X, lengths)
    ref_logp, ref_posteriors = ref.score_samples(X, lengths)
    assert logp == pytest.approx(ref_logp, rel=1e-10)
    np.testing.assert_allclose(posteriors, ref_posteriors, atol=1e-10)
    np.testing.assert_allclose(model.predict_proba(seqs), ref.predict_proba(X, lengths),
                               atol=1e-10)
    np.testing.assert_allclose(posteriors.sum(axis=1), 1.0, rtol=1e-12)
    np.testing.assert_array_equal(model.predict(X, lengths), ref.predict(X, lengths))
    np.testing.assert_array_equal(model.predict(seqs[0]), ref.predict(X[:lengths[0]]))


def test_posteriors_of_an_impossible_sequence_are_an_error():
    model = DiscreteHMM(2, 3, "ergodic", random_state=0, floor=0.0).fit(
        [np.array([0, 1, 0, 1] * 5)])
    with pytest.raises(ValueError, match="sequence 1 has probability zero"):
        model.predict_proba([np.array([0, 1]), np.array([2, 2])])


@pytest.mark.parametrize("topology, init_params", [("bakis", "ste"), ("ergodic", "te")])
def test_restarts_keep_the_best_of_hmmlearn_fits_from_the_same_starts(topology, init_params):
    """n_init restarts draw their initial transition matrices one after another from
    random_state; hmmlearn fitted from each of them, the best by final score, is ours."""
    seqs = data(4, n=10)
    X, lengths = joined(seqs)
    hand_start = np.array([0.5, 0.3, 0.2])
    model = DiscreteHMM(3, 6, topology, random_state=7, n_init=4, n_iter=30, tol=1e-4,
                        floor=0.0, init_params=init_params)
    if "s" not in init_params:
        model.startprob_ = hand_start
    model.fit(seqs)

    rng = np.random.default_rng(7)
    fits = []
    for _ in range(4):
        start = DiscreteHMM(3, 6, topology).initialize()
        start.transmat_ = random_stochastic(start.transmat_mask, rng)
        if "s" not in init_params:
            start.startprob_ = hand_start
        ref = reference(start, n_iter=30, tol=1e-4, params="ste")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref.fit(X, lengths)
        fits.append((ref.score(X, lengths), ref))
    scores = [s for s, _ in fits]
    assert len(set(np.round(scores, 6))) > 1, "the restarts should end in different optima"
    best = fits[int(np.argmax(scores))][1]
    np.testing.assert_allclose(model.transmat_, best.transmat_, atol=1e-8)
    np.testing.assert_allclose(model.emissionprob_[0], best.emissionprob_, atol=1e-8)
    assert model.n_iter_ == best.monitor_.iter
    assert model.score(X, lengths) == pytest.approx(max(scores), rel=1e-10)


def test_restarts_need_a_random_part():
    with pytest.raises(ValueError, match="n_init=3 restarts need 't' in init_params"):
        DiscreteHMM(3, 6, n_init=3, init_params="se").fit(data())


@pytest.mark.parametrize("params", ["e", "st", "t"])
def test_frozen_parameters_equal_hmmlearn(params):
    seqs = data(5)
    X, lengths = joined(seqs)
    start = DiscreteHMM(3, 6, "ergodic", random_state=0, n_iter=4, tol=None, floor=0.0,
                        params=params).initialize().set_params(init_params="")
    start.emissionprob_ = [np.random.default_rng(1).dirichlet(np.ones(6), size=3)]
    frozen = {name: np.copy(getattr(start, name)[0] if name == "emissionprob_" else
                            getattr(start, name))
              for name, letter in zip(("startprob_", "transmat_", "emissionprob_"), "ste")
              if letter not in params}
    ref = reference(start, n_iter=4, tol=-np.inf, params=params)
    start.fit(seqs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref.fit(X, lengths)
    np.testing.assert_allclose(start.startprob_, ref.startprob_, atol=1e-10)
    np.testing.assert_allclose(start.transmat_, ref.transmat_, atol=1e-10)
    np.testing.assert_allclose(start.emissionprob_[0], ref.emissionprob_, atol=1e-10)
    for name, value in frozen.items():
        got = getattr(start, name)
        np.testing.assert_array_equal(got[0] if name == "emissionprob_" else got, value)


def test_a_parameter_neither_initialized_nor_set_is_named():
    with pytest.raises(RuntimeError, match=r"emissionprob_ is not set: call fit\(\) \(with "
                                           r"'e' in init_params\)"):
        DiscreteHMM(3, 6, init_params="st").fit(data())


def test_default_tol_stops_early_and_reports_convergence():
    seqs = data(6)
    model = DiscreteHMM(3, 6, random_state=0, n_iter=500).fit(seqs)
    assert model.tol == 1e-2 and model.converged_ and model.n_iter_ < 500
    gains = np.diff(model.history_)
    assert gains[-1] < 1e-2 and np.all(gains[:-1] >= 1e-2)
    assert model.monitor_.history == list(model.history_)
    assert model.monitor_.iter == model.n_iter_ == len(model.history_)
    full = DiscreteHMM(3, 6, random_state=0, n_iter=model.n_iter_ + 5, tol=None).fit(seqs)
    assert full.n_iter_ == model.n_iter_ + 5 and not full.converged_
    np.testing.assert_array_equal(full.history_[:model.n_iter_], model.history_)
    capped = DiscreteHMM(3, 6, random_state=0, n_iter=2).fit(seqs)
    assert capped.n_iter_ == 2 and not capped.converged_


def test_verbose_prints_every_iteration_to_stderr(capsys):
    model = DiscreteHMM(3, 6, random_state=0, n_iter=4, tol=None, verbose=True).fit(data())
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 4
    k, loglik, gain = lines[-1].split()
    assert int(k) == 3 and float(loglik) == pytest.approx(model.history_[3], abs=1e-6)
    assert float(gain) == pytest.approx(model.history_[3] - model.history_[2], abs=1e-6)
    DiscreteHMM(3, 6, random_state=0, n_iter=2).fit(data())
    assert capsys.readouterr().err == ""


def test_fit_overrides_apply_to_one_call_only():
    seqs = data()
    model = DiscreteHMM(3, 6, random_state=0, n_iter=9, tol=None)
    model.fit(seqs, n_iter=2)
    assert model.n_iter_ == 2 and model.n_iter == 9
    trained = model.transmat_.copy()
    model.fit(seqs, n_iter=1, init=False)  # continues from the trained model
    three = DiscreteHMM(3, 6, random_state=0, n_iter=3, tol=None).fit(seqs)
    assert model.history_[0] == pytest.approx(three.history_[2], rel=1e-12)
    np.testing.assert_allclose(model.transmat_, three.transmat_, rtol=1e-10)
    assert not np.array_equal(model.transmat_, trained)
    with pytest.raises(TypeError, match=r"unexpected keyword argument\(s\) \['n_states'\]"):
        model.fit(seqs, n_states=4)
    with pytest.raises(TypeError, match="init or init_params, not both"):
        model.fit(seqs, init=False, init_params="")
    with pytest.raises(ValueError, match="floor must be in"):
        model.fit(seqs, floor=0.5)


@pytest.mark.parametrize("topology", ["ergodic", "bakis"])
def test_aic_and_bic_from_the_free_parameters(topology):
    seqs = data(7)
    X, lengths = joined(seqs)
    model = DiscreteHMM(3, 6, topology, random_state=0).fit(seqs)
    k, logp, n = model.free_parameters(), model.score(seqs), len(X)
    assert model.aic(seqs) == pytest.approx(-2 * logp + 2 * k, rel=1e-12)
    assert model.bic(X, lengths) == pytest.approx(-2 * logp + k * np.log(n), rel=1e-12)
    if topology == "ergodic":  # hmmlearn counts every entry, so only ergodic agrees
        ref = reference(model)
        assert model.aic(X, lengths) == pytest.approx(ref.aic(X, lengths), rel=1e-10)
        assert model.bic(X, lengths) == pytest.approx(ref.bic(X, lengths), rel=1e-10)
    frozen = DiscreteHMM(3, 6, topology, params="e")
    assert frozen.free_parameters() == 3 * 5


def test_partial_fit_counts_are_dropped_by_a_new_fit():
    seqs = data()
    model = DiscreteHMM(3, 6, random_state=0).partial_fit(seqs[:2])
    assert model.stats_.n_sequences == 2
    model.fit(seqs)
    assert not hasattr(model, "stats_")
    model.partial_fit(seqs[:1])
    assert model.stats_.n_sequences == 1


def test_masked_arrays_are_refused():
    seq = np.ma.masked_array([0, 1, 2, 1], mask=[0, 0, 1, 0])
    model = DiscreteHMM(2, 3, random_state=0).fit([np.array([0, 1, 2, 1])])
    for call in (lambda: model.fit([seq]), lambda: model.score(seq),
                 lambda: model.fit(seq, [4]), lambda: model.viterbi(seq),
                 lambda: model.log_increments(seq), lambda: model.predict(seq)):
        with pytest.raises(TypeError, match="masked array"):
            call()
    traj = np.ma.masked_invalid(np.r_[np.zeros(10), np.nan, np.ones(10)][:, None])
    with pytest.raises(TypeError, match="trajectory 0 is a masked array"):
        SymbolEncoder(window=4, n_levels=2).fit([traj])
