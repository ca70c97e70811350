"""study=toy's interval coverage with the source's term of Eq. 7 held out: the split of
the source's runs, that the held-out term never scores what trained the HMM, the rows
it writes beside the in-sample ones, and the setting's checks."""

from pathlib import Path

import numpy as np
import pytest
from test_studies import composed

from studies._app.run import RunContext, resolve
from studies.toy import study as toy_study


def test_split_runs_parts_are_disjoint_whole_and_seeded():
    train, held_out = toy_study.split_runs(20, 0.5, seed=3)
    assert len(train) == toy_study.n_train_runs(20, 0.5) == 10
    assert not set(train) & set(held_out)
    assert sorted([*train, *held_out]) == list(range(20))
    assert list(train) == sorted(train) and list(held_out) == sorted(held_out)
    again = toy_study.split_runs(20, 0.5, seed=3)
    assert all(np.array_equal(a, b) for a, b in zip((train, held_out), again))
    other = toy_study.split_runs(20, 0.5, seed=4)[0]
    assert not np.array_equal(train, other)  # at random, not the first runs
    assert len(toy_study.split_runs(20, 0.3, seed=3)[0]) == 6


def _contains(pieces, piece) -> bool:
    return any(len(p) == len(piece) and np.array_equal(p, piece) for p in pieces)


def test_held_out_source_term_scores_no_training_run_and_rows_sit_beside_old(monkeypatch):
    """Spy on what each fit trains on and what each interval takes as the source: the
    held-out fit's codebook and HMM see only its training runs, its intervals' source
    pieces come from the other runs only, and the in-sample fit (the old rows) still
    scores the HMM's own training pieces."""
    study, _ = resolve(composed("study=toy", "scale=smoke", "study.hmm.n_iter=4",
                                "study.n_boot=50", "study.coverage_runs=2",
                                "study.coverage_development=1"))
    ctx = RunContext(Path("unused"), 0, "smoke", cache=None, recording=None)
    fits, sources = [], []
    encode, train_hmm = toy_study.encode, toy_study.train_hmm
    bootstrap = toy_study.bootstrap_similarity

    def spy_encode(config, sets, codebook_sets, seed):
        encoder, symbols = encode(config, sets, codebook_sets, seed)
        fits.append({"sets": sets, "codebook": codebook_sets, "symbols": symbols})
        return encoder, symbols

    def spy_train(config, encoder, symbols, *args, **kwargs):
        system = train_hmm(config, encoder, symbols, *args, **kwargs)
        fits[-1]["trained"], fits[-1]["system"] = symbols, system
        return system

    def spy_bootstrap(hmm, source_sequences, other_sequences, **kwargs):
        sources.append((len(fits) - 1, source_sequences))
        return bootstrap(hmm, source_sequences, other_sequences, **kwargs)

    monkeypatch.setattr(toy_study, "encode", spy_encode)
    monkeypatch.setattr(toy_study, "train_hmm", spy_train)
    monkeypatch.setattr(toy_study, "bootstrap_similarity", spy_bootstrap)
    toy_study._coverage(study, ctx)

    n_train = toy_study.n_train_runs(study.n_runs, study.coverage_train_fraction)
    assert len(fits) == 2 * study.coverage_runs  # in sample, then held out, per replication
    for in_sample, held in zip(fits[::2], fits[1::2]):
        assert in_sample["codebook"] == ("system",)
        assert in_sample["trained"] is in_sample["symbols"]["system"]
        assert held["codebook"] == ("system/train",) and "system" not in held["sets"]
        assert held["trained"] is held["symbols"]["system/train"]
        train, scored = held["sets"]["system/train"], held["sets"]["system/held_out"]
        assert len(train) == n_train and len(scored) == study.n_runs - n_train
        assert not any(_contains(train, x) for x in scored)  # runs, not pieces, split
        source = in_sample["sets"]["system"]
        assert all(_contains(source, x) for x in [*train, *scored])
    per_fit = len(toy_study.MODELS + ("system_fresh",)) * len(toy_study.METHODS)
    assert len(sources) == per_fit * len(fits)
    for fit, pieces in sources:
        training = fits[fit]["system"].pieces_
        if fit % 2:  # held out: none of the HMM's training pieces, all the other runs'
            assert not any(_contains(training, p) for p in pieces)
            assert len(pieces) == len(fits[fit]["system"].cut(
                fits[fit]["symbols"]["system/held_out"]))
        else:
            assert len(pieces) == len(training)
            assert all(np.array_equal(p, q) for p, q in zip(pieces, training))

    rows = ctx.results.to_frame().set_index("quantity")
    old = [q for q in rows.index if "held_out_source" not in q]
    new = [q for q in rows.index if "/held_out_source/" in q and "/expanded/" not in q]
    expanded = [q for q in rows.index if "/expanded/held_out_source/" in q]
    assert len(old) == len(new) == len(expanded) == per_fit * 2
    for quantity in old:
        name, method, half = quantity.split("/")[1:]
        assert f"coverage/{name}/{method}/held_out_source/{half}" in new
        assert f"coverage/{name}/{method}/expanded/held_out_source/{half}" in expanded
    assert list(rows.index[:len(old)]) == old  # the old rows first, as before
    values = rows.loc[new, "reproduced"].astype(float)
    assert ((values >= 0) & (values <= 1)).all()
    assert f"the other {n_train}" in rows.loc[new[0], "note"]


@pytest.mark.parametrize("fraction", [0.0, 1.0, 0.95, -0.2])
def test_train_fraction_must_leave_runs_on_both_sides(fraction):
    with pytest.raises(ValueError, match="study.coverage_train_fraction must be"):
        toy_study.ToyStudy(n_runs=6, coverage_train_fraction=fraction)
    toy_study.ToyStudy(n_runs=6, coverage_train_fraction=0.2)  # 1 of 6 trains: fine


def test_the_coverage_table_shows_both_source_terms_from_the_committed_run():
    """docs/trust_sigma.md's table puts each set's held-out-source rows (percentile and
    expanded) under its in-sample one and counts each term's held-out cells."""
    from studies import docs
    from studies.sigma import page

    frame = page.read(docs.COVERAGE)
    lines = page.coverage(frame)
    model2 = [line for line in lines if line.startswith("| model 2 |")]
    assert [line.split(" | ")[1] for line in model2] == ["in sample", "held out",
                                                          "held out, expanded interval"]
    held = float(frame.loc["coverage/model2/block/held_out_source/held_out", "reproduced"])
    assert model2[1].split(" | ")[3].endswith(f"/ {held:.2f}")  # blocks, held out
    changed = frame.copy()
    for method in toy_study.METHODS:
        for name in ("system_fresh", *toy_study.MODELS):
            changed.loc[f"coverage/{name}/{method}/held_out_source/held_out",
                        "reproduced"] = "0.95"
    assert "source term held out, 12 of 12 (range 0.95-0.95)" in page.coverage(changed)[-1]
    assert lines[-2].startswith("Runs per half:")
