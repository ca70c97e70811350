"""Fixtures that several test modules share."""

import numpy as np
import pytest

from hmmskill.examples import EXPERT, OTHER, write_style_set


@pytest.fixture(scope="module")
def styles(tmp_path_factory):
    """Demonstrations, fresh runs of the same HMM, and runs of another HMM."""
    root = tmp_path_factory.mktemp("styles")
    rng = np.random.default_rng(7)
    write_style_set(root / "demos", "demo", EXPERT, 10, 24.0, rng)
    write_style_set(root / "fresh", "fresh", EXPERT, 8, 24.0, rng)
    write_style_set(root / "other", "other", OTHER, 8, 24.0, rng)
    return root
