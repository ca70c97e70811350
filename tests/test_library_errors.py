"""Issue 14, the library side: every bad input a clear error that names the argument,
and no silent wrong result from the encoder."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hmmskill import (
    DiscreteHMM,
    SymbolEncoder,
    stochastic_similarity,
    symmetric_similarity,
)
from hmmskill.similarity import bootstrap_similarity, similarity_matrix
from hmmskill.spectra import Normalizer


def fitted(seed=0, M=4):
    rng = np.random.default_rng(seed)
    seqs = [rng.integers(0, M, size=30) for _ in range(4)]
    return DiscreteHMM(3, M, random_state=0).fit(seqs), seqs


def signals(seed=0, n=4, t=200, d=2):
    rng = np.random.default_rng(seed)
    return [np.cumsum(rng.standard_normal((t, d)), axis=0) for _ in range(n)]


# ---------------------------------------------------------------- DiscreteHMM.load
def saved_arrays(tmp_path, topology="bakis"):
    model, _ = fitted()
    model = DiscreteHMM(3, 4, topology, floor=1e-3, n_iter=7).initialize()
    model.save(tmp_path / "m.npz")
    with np.load(tmp_path / "m.npz") as data:
        return model, dict(data)


def write(path, arrays, **header_changes):
    header = json.loads(str(arrays["header"]))
    for key, value in header_changes.items():
        if value is None:
            header.pop(key)
        else:
            header[key] = value
    np.savez(path, **{**arrays, "header": np.array(json.dumps(header))})
    return path


def test_save_load_keeps_the_training_settings(tmp_path):
    model, _ = saved_arrays(tmp_path)
    loaded = DiscreteHMM.load(tmp_path / "m.npz")
    assert loaded.floor == 1e-3 and loaded.n_iter == 7 and loaded.tol == model.tol


@pytest.mark.parametrize("change, message", [
    ({"n_symbols": None}, "bad header"),
    ({"n_symbols": []}, "n_symbols must be a positive int"),
    ({"n_symbols": "16"}, "n_symbols must be a positive int"),
    ({"n_states": None}, "bad header"),
    ({"topology": "circular"}, "topology must be one of"),
    ({"training": {"floor": 0.9}}, "floor must be in"),
    ({"training": {"seed": 1}}, "unknown training settings"),
])
def test_load_rejects_bad_headers_with_value_error(tmp_path, change, message):
    _, arrays = saved_arrays(tmp_path)
    with pytest.raises(ValueError, match=message):
        DiscreteHMM.load(write(tmp_path / "bad.npz", arrays, **change))


def test_load_rejects_a_plain_npy_and_missing_arrays(tmp_path):
    np.save(tmp_path / "plain.npy", np.eye(3))
    with pytest.raises(ValueError, match="holds one array"):
        DiscreteHMM.load(tmp_path / "plain.npy")
    _, arrays = saved_arrays(tmp_path)
    del arrays["emission_0"]
    with pytest.raises(ValueError, match="missing array 'emission_0'"):
        DiscreteHMM.load(write(tmp_path / "short.npz", arrays))
    np.savez(tmp_path / "noheader.npz", startprob=np.ones(1))
    with pytest.raises(ValueError, match="not a readable hmmskill model file"):
        DiscreteHMM.load(tmp_path / "noheader.npz")
    with pytest.raises(FileNotFoundError):
        DiscreteHMM.load(tmp_path / "absent.npz")


def test_load_of_pickled_data_never_advises_pickle(tmp_path):
    np.save(tmp_path / "objects.npy", np.array([{"a": 1}], dtype=object))
    (tmp_path / "objects.npy").rename(tmp_path / "objects.npz")
    with pytest.raises(ValueError, match="holds pickled Python objects") as error:
        DiscreteHMM.load(tmp_path / "objects.npz")
    assert "allow_pickle" not in str(error.value)


def test_save_into_a_folder_or_under_a_file_names_the_path_given(tmp_path):
    hmm, _ = saved_arrays(tmp_path)
    with pytest.raises(IsADirectoryError, match=f"cannot write {tmp_path}: it is a folder"):
        hmm.save(tmp_path)
    (tmp_path / "plain").write_text("x")
    target = tmp_path / "plain" / "sub" / "model.npz"
    with pytest.raises(NotADirectoryError,
                       match=f"cannot write {target}: {tmp_path / 'plain'} is a file"):
        hmm.save(target)
    assert not list(tmp_path.rglob("*.part"))  # no temporary file left behind


def test_a_bakis_file_with_backward_transitions_is_rejected(tmp_path):
    _, arrays = saved_arrays(tmp_path)
    A = arrays["transmat"].copy()
    A[2] = [0.2, 0.0, 0.8]  # state 2 back to state 0
    arrays["transmat"] = A
    with pytest.raises(ValueError, match=r"transmat_ is non-zero at \(2, 0\), which the "
                                         r"bakis topology \(max_jump=2\) does not allow"):
        DiscreteHMM.load(write(tmp_path / "back.npz", arrays))
    upper = np.triu(np.ones((3, 3)))
    arrays["transmat"] = upper / upper.sum(axis=1, keepdims=True)
    arrays["startprob"] = np.array([0.5, 0.5, 0.0])
    with pytest.raises(ValueError, match=r"startprob_ is non-zero at \(1,\)"):
        DiscreteHMM.load(write(tmp_path / "start.npz", arrays))


def test_bakis_jumps_beyond_max_jump_are_rejected_when_set_by_hand():
    model = DiscreteHMM(4, 3, max_jump=1).initialize()
    model.transmat_ = np.array([[0.5, 0.3, 0.2, 0], [0, 0.5, 0.5, 0], [0, 0, 0.5, 0.5],
                                [0, 0, 0, 1.0]])
    with pytest.raises(ValueError, match=r"non-zero at \(0, 2\).*max_jump=1"):
        model.score(np.array([0, 1, 2]))


# ---------------------------------------------------------------- settings
@pytest.mark.parametrize("kwargs, message", [
    ({"n_states": 3, "n_symbols": "16"},
     "n_symbols must be a positive int or a non-empty list of positive ints"),
    ({"n_states": True, "n_symbols": 4}, "n_states must be a positive int, got True"),
    ({"n_states": 3.0, "n_symbols": 4}, "n_states must be a positive int"),
    ({"n_states": 3, "n_symbols": [True, 4]}, "n_symbols must be"),
    ({"n_states": 3, "n_symbols": [4, 0]}, "n_symbols must be"),
    ({"n_states": 3, "n_symbols": []}, "n_symbols must be"),
    ({"n_states": 3, "n_symbols": 4, "max_jump": True}, "max_jump must be an int >= 1"),
    ({"n_states": 3, "n_symbols": 4, "n_iter": True}, "n_iter must be an int >= 1"),
    ({"n_states": 3, "n_symbols": 4, "n_init": 0}, "n_init must be an int >= 1"),
    ({"n_states": 3, "n_symbols": 4, "tol": float("nan")}, "tol must be a number or None"),
    ({"n_states": 3, "n_symbols": 4, "tol": "1e-2"}, "tol must be a number or None"),
    ({"n_states": 3, "n_symbols": 16, "floor": 0.1},
     r"floor must be in \[0, 1/16 = 0.0625\) for n_symbols=16"),
    ({"n_states": 3, "n_symbols": [4, 16], "floor": 1 / 16}, r"floor must be in \[0, 1/16"),
    ({"n_states": 3, "n_symbols": 4, "floor": -1e-9}, "floor must be in"),
    ({"n_states": 3, "n_symbols": 4, "params": "stx"}, "params must be a string of the letters"),
    ({"n_states": 3, "n_symbols": 4, "init_params": None}, "init_params must be a string"),
    ({"n_states": 3, "n_symbols": 4, "backend": "cuda"}, "backend must be one of"),
    ({"n_states": 5, "n_symbols": 8, "random_state": -1},
     "random_state must be None, an int >= 0 or a numpy Generator, got -1"),
    ({"n_states": 5, "n_symbols": 8, "random_state": 0.5}, "random_state must be None"),
])
def test_bad_settings_name_the_argument(kwargs, message):
    with pytest.raises(ValueError, match=message):
        DiscreteHMM(**kwargs)


def test_floor_just_below_one_over_m_is_allowed():
    DiscreteHMM(3, 16, floor=np.nextafter(1 / 16, 0))
    DiscreteHMM(3, 16, floor=0)
    DiscreteHMM(3, 4, tol=-np.inf)  # hmmlearn's "never stop" is allowed


def test_partial_fit_checks_its_floor():
    model, seqs = fitted(M=16)
    with pytest.raises(ValueError, match=r"floor must be in \[0, 1/16"):
        model.partial_fit(seqs, floor=0.9)
    assert not hasattr(model, "stats_")  # nothing was accumulated
    model.partial_fit(seqs, floor=0.05)
    # Floored, then renormalized: a row sums to at most 1 + M * floor before that.
    assert model.emissionprob_[0].min() >= 0.05 / (1 + 16 * 0.05)


# ---------------------------------------------------------------- similarity
def test_bootstrap_needs_replicates():
    model, seqs = fitted()
    for n_boot in (0, -3, 2.5, True):
        with pytest.raises(ValueError, match="n_boot must be an int >= 1"):
            bootstrap_similarity(model, seqs, seqs, n_boot=n_boot)
    low, high, reps = bootstrap_similarity(model, seqs, seqs, n_boot=1, random_state=0)
    assert reps.shape == (1,) and low == high


def test_empty_sets_are_named():
    model, seqs = fitted()
    with pytest.raises(ValueError, match="other_sequences is empty"):
        stochastic_similarity(model, seqs, [])
    with pytest.raises(ValueError, match="source_sequences is empty"):
        bootstrap_similarity(model, [], seqs)
    with pytest.raises(ValueError, match="sequences_v is empty"):
        symmetric_similarity(model, model, seqs, [])
    with pytest.raises(ValueError, match=r"sequences\['policy'\] is empty"):
        similarity_matrix({"source": model}, {"source": seqs, "policy": []})
    with pytest.raises(ValueError, match=r"sequences\['policy'\]: sequence 1: symbol 9"):
        similarity_matrix({"source": model}, {"source": seqs, "policy": [seqs[0], [9]]})


# ---------------------------------------------------------------- the encoder
@pytest.mark.parametrize("spectrum", ["amplitude", "power"])
def test_input_far_outside_the_source_range_gets_codewords_by_direction_not_symbol_zero(
        spectrum):
    # A diverging model's output: far out, each window's nearest codeword is the one its
    # spectrum points at, the same at any scale, and not codeword 0 for all.
    source = signals()
    encoder = SymbolEncoder(window=8, n_levels=8, spectrum=spectrum, random_state=0).fit(source)
    far = [encoder.encode(source[1] * scale) for scale in (1e10, 1e60)]
    np.testing.assert_array_equal(far[0], far[1])
    assert len(np.unique(far[0])) > 1


def test_input_whose_spectra_overflow_is_an_error_naming_the_trajectory():
    source = signals()
    encoder = SymbolEncoder(window=8, n_levels=8, spectrum="power", random_state=0).fit(source)
    with pytest.raises(ValueError, match=r"trajectory 1\b.*overflow"):
        encoder.transform([source[0], source[1] * 1e200])


def test_a_source_whose_variance_overflows_is_named():
    source = signals()
    source[2][17, 1] = 1e300
    with pytest.raises(ValueError, match=r"dimension 1: its mean or variance overflows "
                                         r"\(trajectory 2, sample 17 is 1e\+300\)"):
        SymbolEncoder(window=8, n_levels=4).fit(source)


@settings(max_examples=25, deadline=None)
@given(exponent=st.integers(-450, 450), layout=st.sampled_from(["joined", "streams"]))
def test_symbols_do_not_depend_on_the_units(exponent, layout):
    """Scaling every trajectory by a power of two is exact, so it must change nothing:
    not the normalizer's constant-dimension rule, not a codeword."""
    source = signals(3, n=3, t=120)
    source[0][:, 1] = 5.0  # one dimension constant in one trajectory only
    c = 2.0 ** exponent
    a = SymbolEncoder(window=8, n_levels=4, layout=layout, random_state=0).fit_transform(source)
    b = SymbolEncoder(window=8, n_levels=4, layout=layout, random_state=0).fit_transform(
        [x * c for x in source])
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)


def test_normalizer_constant_rule_is_relative():
    tiny = [np.c_[np.linspace(0, 1e-20, 50), np.full(50, 3e-20)]]
    normalizer = Normalizer().fit(tiny)
    assert list(normalizer.constant_) == [False, True]
    assert normalizer.scale_[0] == pytest.approx(np.std(tiny[0][:, 0]))


def test_complex_input_is_refused():
    source = signals()
    with pytest.raises(TypeError, match="trajectory 1 is complex"):
        SymbolEncoder(window=8, n_levels=4).fit([source[0], source[1] * (1 + 1j)])
    encoder = SymbolEncoder(window=8, n_levels=4, random_state=0).fit(source)
    with pytest.raises(TypeError, match="trajectory 0 is complex"):
        encoder.encode(source[0].astype(complex))


def test_one_codeword_is_an_error():
    with pytest.raises(ValueError, match="n_levels must be an integer >= 2"):
        SymbolEncoder(window=8, n_levels=1).fit(signals())
    with pytest.raises(ValueError, match="n_levels must be a positive integer, got True"):
        SymbolEncoder(window=8, n_levels=True)


@pytest.mark.parametrize("layout, where", [("joined", "the joined spectra"),
                                           ("streams", "stream 0")])
def test_more_levels_than_distinct_spectra_names_n_levels(layout, where):
    source = signals(t=40)  # 4 x 9 windows of 8 samples
    with pytest.raises(ValueError, match=rf"codebook of {where}: X has 36 distinct vectors, "
                                         r"fewer than n_levels=64.*lower n_levels"):
        SymbolEncoder(window=8, n_levels=64, layout=layout).fit(source)


def test_a_source_that_cannot_tell_windows_apart_is_an_error():
    constant = [np.full((100, 2), 3.0), np.full((60, 2), 3.0)]
    with pytest.raises(ValueError, match="X has 1 distinct vectors, fewer than n_levels=2"):
        SymbolEncoder(window=8, n_levels=2).fit(constant)
