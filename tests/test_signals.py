"""Runs stopped from outside (SIGTERM from kill, timeout or Slurm; Ctrl-C) end cleanly:
one line, a non-zero status, nothing half-written, and no lock left behind."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def start(tmp_path, *args):
    """A paper-scale driving run, stopped long before its minute is up (a smoke run can
    end within the moment ``wait_for_work`` waits); ``args`` (flags first) added in
    front of its overrides."""
    return subprocess.Popen([sys.executable, "-m", "studies", *args, "study=driving",
                             "scale=paper", f"cache_dir={tmp_path / 'cache'}"], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, env=dict(os.environ, MUJOCO_GL="egl"))


def started(folder: Path) -> bool:
    """Whether a run under ``folder`` has begun its study (its log says so)."""
    return any("study driving at scale paper" in log.read_text()
               for log in folder.rglob("study.log"))


def wait_for_work(proc, folder: Path, timeout=120.0) -> None:
    """Until a run under ``folder`` has started its study, and a moment more."""
    end = time.monotonic() + timeout
    while not started(folder):
        assert proc.poll() is None, proc.communicate()[1][-2000:]
        assert time.monotonic() < end, "the run never started its recording"
        time.sleep(0.1)
    time.sleep(1.5)


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.rglob("*")
                  if p.name.endswith(".part") or p.name == ".owner.lock")


@pytest.mark.parametrize("signum, status, what", [
    (signal.SIGTERM, 143, "terminated (SIGTERM)"),
    (signal.SIGINT, 130, "interrupted"),
])
def test_a_stopped_run_says_so_in_one_line_and_leaves_nothing_half_written(
        tmp_path, signum, status, what):
    run = tmp_path / "run"
    proc = start(tmp_path, f"hydra.run.dir={run}")
    wait_for_work(proc, run)
    os.kill(proc.pid, signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == status
    assert f"{what}: the run in {run} is incomplete (no results.csv)" in err
    assert "Traceback" not in err
    assert not (run / "results.csv").exists()
    assert leftovers(run) == []
    assert "incomplete, no results.csv" in (run / "study.log").read_text()


def test_a_job_terminated_under_submitit_fails_alone_and_the_sweep_reports(tmp_path):
    """As Slurm would: SIGTERM to the job's own process, not to the launcher."""
    sweep = tmp_path / "sweep"
    proc = start(tmp_path, "--multirun", "hydra/launcher=submitit_local", "seed=0",
                 f"hydra.sweep.dir={sweep}")
    wait_for_work(proc, sweep)
    jobs = subprocess.run(["pgrep", "-P", str(proc.pid)], capture_output=True,
                          text=True).stdout.split()
    assert jobs, "submitit_local runs each job in a child process"
    for pid in jobs:
        os.kill(int(pid), signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert "1 job(s) of the sweep failed" in err and "Traceback" not in err
    job = next(sweep.glob("0_driving*"))
    assert not (job / "results.csv").exists()
    assert "terminated (SIGTERM)" in (job / "study.log").read_text()
    assert (sweep / "report.md").is_file()
    assert leftovers(sweep) == []


def test_a_stop_that_arrives_inside_a_finalizer_is_raised_after_it():
    """An exception raised in a ``__del__`` is printed and lost; numba's compiler runs
    llvmlite's by the thousand, and a Ctrl-C there was lost (the run went on to the
    end). The handler waits until the finalizer is over, then raises."""
    code = (
        "import gc, os, signal, time\n"
        "from studies.__main__ import _stop_on_signals\n"
        "_stop_on_signals()\n"
        "class Slow:\n"
        "    def __del__(self):\n"
        "        os.kill(os.getpid(), signal.SIGINT)\n"
        "        time.sleep(0.2)\n"
        "try:\n"
        "    Slow()\n"
        "    gc.collect()\n"
        "    for _ in range(200):\n"
        "        time.sleep(0.01)\n"
        "    print('lost')\n"
        "except KeyboardInterrupt:\n"
        "    print('raised')\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, cwd=ROOT)
    assert proc.stdout.strip() == "raised", proc.stderr
    assert "Exception ignored" not in proc.stderr
