"""Fixtures that several test modules share."""

import fcntl
import os
import subprocess
import sys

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


SM2_SPACES = ("cartesian", "joint", "velocity")


@pytest.fixture(scope="session")
def session_root(tmp_path_factory, worker_id):
    """A folder of this test session that every pytest-xdist worker shares (each
    worker's own base folder is a child of it), or the base folder without workers."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if worker_id != "master" else base


@pytest.fixture(scope="session")
def sigma_studies_cache(session_root):
    """One cache for the session's sigma studies (sensitivity, measures), whichever
    workers run them: their smoke models are trained once."""
    return session_root / "sigma_studies_cache"


@pytest.fixture(scope="session")
def sm2_smoke_runs(session_root):
    """The three SM^2 studies at smoke scale from the command line, one after the other,
    sharing one cache: space -> (run folder, the command's output). Made once per test
    session, by whichever pytest-xdist worker asks first (the others wait on a lock),
    for every module that reads them: the studies' own tests, the correction's, the
    recordings'."""
    root = session_root / "sm2-smoke"
    root.mkdir(exist_ok=True)
    env = dict(os.environ, MUJOCO_GL="egl", HYDRA_FULL_ERROR="1")
    with open(root / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
        if not (root / "done").exists():
            for space in SM2_SPACES:
                proc = subprocess.run(
                    [sys.executable, "-m", "studies", f"study=sm2_{space}", "scale=smoke",
                     f"hydra.run.dir={root / space}", f"cache_dir={root / 'cache'}"],
                    cwd=root, env=env, capture_output=True, text=True, timeout=300)
                assert proc.returncode == 0, proc.stderr[-3000:]
                (root / f"{space}.out").write_text(proc.stdout + proc.stderr)
            (root / "done").write_text("")
    return {space: (root / space, (root / f"{space}.out").read_text())
            for space in SM2_SPACES}
