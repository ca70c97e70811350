"""Progress on long work (issue 13): bars on a terminal, silence in logs and CI."""

import fcntl
import os
import pty
import struct
import subprocess
import sys
import termios

from hmmskill.io import progress as bars


def test_bars_are_off_unless_the_output_is_a_terminal(monkeypatch):
    monkeypatch.delenv("HMMSKILL_PROGRESS", raising=False)
    monkeypatch.setattr(sys, "stderr", open(os.devnull, "w"))  # noqa: SIM115
    with bars.progress(range(3), desc="x") as bar:
        assert bar.disable
    monkeypatch.setenv("HMMSKILL_PROGRESS", "1")
    with bars.progress(range(3), desc="x") as bar:
        assert not bar.disable


def test_a_sweeps_job_labels_its_bars_and_keeps_its_line(monkeypatch):
    monkeypatch.setenv("HMMSKILL_PROGRESS", "1")
    try:
        bars.set_job("job 3: ", 1)
        with bars.progress(total=2, desc="Baum-Welch") as bar:
            assert bar.desc == "job 3: Baum-Welch" and bar.pos in (1, -1)
    finally:
        bars.set_job()


def toy(tmp_path, stderr):
    env = {k: v for k, v in os.environ.items() if k != "HMMSKILL_PROGRESS"}
    env.update(MUJOCO_GL="egl", HYDRA_FULL_ERROR="0")
    return subprocess.Popen([sys.executable, "-m", "studies", "study=toy", "scale=smoke",
                             f"hydra.run.dir={tmp_path / 'run'}"], cwd=tmp_path, env=env,
                            stdout=subprocess.DEVNULL, stderr=stderr)


def test_a_run_on_a_terminal_shows_baum_welch_and_a_log_does_not(tmp_path):
    leader, follower = pty.openpty()
    # a new pty is 0 columns wide, and tqdm fits its bar to the width
    fcntl.ioctl(follower, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    try:
        proc = toy(tmp_path, follower)
        os.close(follower)  # the child holds the terminal now; read while it runs
        chunks = []
        while True:
            try:
                chunk = os.read(leader, 65536)
            except OSError:  # the terminal closed
                break
            if not chunk:
                break
            chunks.append(chunk)
    finally:
        os.close(leader)
    assert proc.wait(timeout=300) == 0
    shown = b"".join(chunks).decode(errors="replace")
    assert "Baum-Welch" in shown and "iteration" in shown
    (tmp_path / "run" / "results.csv").unlink()
    logged = toy(tmp_path, subprocess.PIPE)
    _, stderr = logged.communicate(timeout=300)
    assert logged.returncode == 0
    assert b"Baum-Welch" not in stderr and b"\r" not in stderr


def test_drives_and_cascade_training_show_their_progress(monkeypatch, capsys):
    import numpy as np

    from hmmskill.cascade import CascadeNetwork
    from hmmskill.worlds.driving import Road, drive, make_driver

    road = Road.from_segments([("straight", 300.0)], lane_width=6.0)
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 2))
    for setting, shown in (("1", True), ("0", False)):
        monkeypatch.setenv("HMMSKILL_PROGRESS", setting)
        drive(road, make_driver("stan"), 20, seed=0)
        CascadeNetwork(n_hidden=2, candidate_epochs=5, random_state=0).fit(X, X[:, 0] ** 2)
        err = capsys.readouterr().err
        assert ("driving:" in err and "/20 " in err) is shown  # the bar over the 20 steps
        assert ("cascade network:" in err and "/2 " in err) is shown  # over the 2 units
