"""study=sensitivity at smoke scale: its rows, its findings and spreads, and its base
setting against study=toy's own sigma."""

import os
import re
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest


def smoke(tmp_path_factory, study, cache):
    tmp = tmp_path_factory.mktemp(study)
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.run([sys.executable, "-m", "studies", f"study={study}", "scale=smoke",
                           f"hydra.run.dir={tmp / 'run'}", f"cache_dir={cache}"],
                          check=False, cwd=tmp, env=env, capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rows = pd.read_csv(tmp / "run" / "results.csv", keep_default_na=False)
    return rows.set_index("quantity"), tmp / "run"


@pytest.fixture(scope="module")
def run(tmp_path_factory, sigma_studies_cache):
    return smoke(tmp_path_factory, "sensitivity", sigma_studies_cache)  # shared with measures


def value(rows, quantity):
    return float(rows.loc[quantity, "reproduced"])


GRIDS = {"n_states": ["3", "5"], "n_levels": ["8", "16"], "window": ["16", "32"],
         "subsequence": ["40", "whole"], "training_fraction": ["0.5", "1"], "init": ["0", "1"]}
CELLS = [f"driving/{v}/{u}" for u in ("oliver", "stan")
         for v in ("oliver", "stan", "oliver_model", "stan_model", "oliver_fresh", "stan_fresh")
         if v != u] + [f"toy/{v}/system" for v in ("system_fresh", "model1", "model2", "model3")]


def test_every_choice_and_value_has_every_cell_with_its_interval(run):
    rows, folder = run
    inside = []
    for choice, labels in GRIDS.items():
        for label in labels:
            for cell in CELLS:
                quantity = f"sensitivity/{choice}/{label}/{cell}"
                note = rows.loc[quantity, "note"]
                low, high = (float(x) for x in note.split("[")[1].split("]")[0].split(","))
                if label == "whole" and cell.startswith("driving/"):
                    # one drive, one piece: nothing to resample (the toy has many runs)
                    assert low == high, quantity
                else:  # resampled pieces: an interval of some width
                    assert low < high, quantity
                inside.append(low <= value(rows, quantity) <= high)
            assert f"sensitivity/{choice}/{label}/symmetric/driving/stan/stan_fresh" in rows.index
    # each interval is the resampling of its own cell: it holds that cell's sigma
    assert np.mean(inside) > 0.9, np.mean(inside)
    names = {p.name for p in (folder / "figures").glob("*.png")}
    assert names == {f"sensitivity_{c}.png" for c in GRIDS}


def test_budget_is_training_symbols_over_free_parameters(run):
    rows, _ = run
    # smoke: 1-min drives, 3000 samples, window 16 hop 8 -> 374 symbols -> 9 pieces of 40.
    # A 5-state Bakis HMM (max jump 2): 2 + 2 + 2 + 1 + 0 transitions, 5 x (16 - 1)
    # emissions = 82 free parameters; 3 states: 2 + 1 + 0 + 3 x 15 = 48.
    assert value(rows, "sensitivity/n_states/5/budget/driving/stan") == pytest.approx(360 / 82)
    assert value(rows, "sensitivity/n_states/3/budget/driving/stan") == pytest.approx(360 / 48)
    # half the pieces (round(4.5) = 4) train the HMM
    assert value(rows, "sensitivity/training_fraction/0.5/budget/driving/stan") == \
        pytest.approx(160 / 82)


def test_findings_follow_the_sigma_rows(run):
    rows, _ = run
    for choice, labels in GRIDS.items():
        holds = [label for label in labels
                 if max(value(rows, f"sensitivity/{choice}/{label}/driving/stan/oliver"),
                        value(rows, f"sensitivity/{choice}/{label}/driving/oliver/stan")) < 0.5]
        assert rows.loc[f"finding/{choice}/styles_far_apart", "reproduced"] == \
            (",".join(holds) or "none")
        own = [label for label in labels
               if value(rows, f"sensitivity/{choice}/{label}/driving/stan_model/stan")
               > value(rows, f"sensitivity/{choice}/{label}/driving/oliver_model/oliver")]
        assert rows.loc[f"finding/{choice}/calm_model_closer_than_sharp", "reproduced"] == \
            (",".join(own) or "none")


def test_training_spread_is_the_range_over_random_starts(run):
    rows, _ = run
    spreads = []
    for cell in CELLS:
        sigmas = [value(rows, f"sensitivity/init/{k}/{cell}") for k in GRIDS["init"]]
        spreads.append(value(rows, f"spread/{cell}/training"))
        assert spreads[-1] == pytest.approx(np.ptp(sigmas))
    assert max(spreads) > 0  # the random start was varied


def test_base_setting_reproduces_the_toy_study(tmp_path_factory, run, sigma_studies_cache):
    """The same seed, inputs, codebook and HMM start as study=toy: the same sigma."""
    rows, _ = run
    toy_rows, _ = smoke(tmp_path_factory, "toy", sigma_studies_cache)
    for name in ("system_fresh", "model1", "model2", "model3"):
        assert value(rows, f"sensitivity/init/0/toy/{name}/system") == \
            pytest.approx(value(toy_rows, f"sigma/{name}"), rel=1e-9)


@pytest.mark.parametrize("override, message", [
    ("study.n_levels_grid=[16,5000]", "the toy system's runs: has 444 distinct spectra"
     r".* fewer than study.n_levels_grid=5000"),
    ("study.window_grid=[8,100000]",
     "the toy system.s runs: study.window_grid=100000 is longer than trajectory 1 "
     r"\(600 samples\)"),
])
def test_grids_larger_than_the_data_fail_before_any_training(tmp_path, override, message):
    proc = subprocess.run([sys.executable, "-m", "studies", "study=sensitivity",
                           "scale=smoke", override, f"hydra.run.dir={tmp_path / 'run'}",
                           f"cache_dir={tmp_path / 'cache'}"], cwd=tmp_path,
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode != 0
    assert re.search("error: " + message, proc.stderr), proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "run" / "results.csv").exists()
    assert not (tmp_path / "cache").exists()  # nothing was simulated or trained yet
