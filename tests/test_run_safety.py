"""A run's safety on the user's machine: it removes only what an earlier run wrote, a
full disk ends it at once with one line, and a read-only cache costs time, not the run.

The full disk and the read-only cache are real where this process may mount (root with
``unshare -m``: a 300 KiB tmpfs, a read-only bind mount); the same defects are also
checked in-process, with the write made to fail, everywhere.
"""

import errno
import functools
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import rerun.blueprint as rrb
from test_byod import run_inprocess

import hmmskill.io.cache as cache_module
from hmmskill.io.cache import ArrayCache
from hmmskill.io.recording import Recording, read_row_counts, series_view
from studies._app import runfolder
from studies._app.run import OutputError

NO_SPACE = os.strerror(errno.ENOSPC)


def app_env(cwd: Path) -> dict:
    return dict(os.environ, MUJOCO_GL="egl", HYDRA_FULL_ERROR="0",
                XDG_CONFIG_HOME=str(cwd / ".config"), XDG_DATA_HOME=str(cwd / ".data"))


def run_app(*args, cwd: Path):
    return subprocess.run([sys.executable, "-m", "studies", *args], cwd=cwd,
                          env=app_env(cwd), capture_output=True, text=True, timeout=300)


def files_under(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


@functools.cache
def can_mount() -> bool:
    """Whether this process may mount in a namespace of its own (root, ``unshare -m``)."""
    if shutil.which("unshare") is None or os.geteuid() != 0:
        return False
    with tempfile.TemporaryDirectory() as point:
        proc = subprocess.run(["unshare", "-m", "sh", "-c",
                               f"mount -t tmpfs -o size=64k tmpfs {point}"],
                              capture_output=True, timeout=30)
    return proc.returncode == 0


needs_mount = pytest.mark.skipif(not can_mount(), reason="cannot mount here (needs root "
                                 "and unshare -m); the in-process tests cover the same")


def in_namespace(script: str, cwd: Path, timeout: float = 240):
    """``script`` (sh) in a mount namespace of its own: its mounts vanish with it."""
    return subprocess.run(["unshare", "-m", "sh", "-c", script], cwd=cwd, env=app_env(cwd),
                          capture_output=True, text=True, timeout=timeout)


# ------------------------------------------------------- 1. only an earlier run's files
def test_a_run_removes_only_what_an_earlier_run_wrote(styles, tmp_path):
    """The user's data in the run folder itself, a report.md and a figures/ of their own:
    all survive a run and a second one; what the first wrote and the second does not is
    removed, unless the user changed it since."""
    run = tmp_path / "run"
    (run / "figures").mkdir(parents=True)
    for path in sorted((styles / "demos").glob("*.csv")):
        shutil.copy(path, run)
    (run / "report.md").write_text("# my notes\n")
    (run / "figures" / "mine.png").write_bytes(b"a figure of my own")
    mine = files_under(run)
    first = run_app("study=validate", "scale=smoke", f"data.source={run}/demo_*.csv",
                    f"hydra.run.dir={run}", cwd=tmp_path)
    assert first.returncode == 0, first.stderr[-3000:]
    log = (run / "study.log").read_text()
    assert f"{run} has no record of an earlier run's outputs" in log
    assert "nothing removed" in log
    for name, data in mine.items():
        if name != "report.md":
            assert (run / name).read_bytes() == data, name
    # the run's report takes the name; the user's is kept beside it
    assert (run / "report.orig.md").read_text() == "# my notes\n"
    assert (run / "report.md").read_text().startswith("# hmmskill")
    assert "report.md: not a run's output; kept as report.orig.md" in log
    record = json.loads((run / runfolder.RECORD_NAME).read_text())["files"]
    assert {"results.csv", "report.md", "recording.rrd", "scores.csv",
            "figures/verdicts.png"} <= set(record)
    assert not set(record) & ({*mine, "report.orig.md"} - {"report.md"})
    for name, (size, mtime) in record.items():
        assert (run / name).stat().st_size == size and (run / name).stat().st_mtime_ns == mtime

    with open(run / "scores.csv", "a") as fh:  # a run's file, changed by the user: theirs
        fh.write("# checked by hand\n")
    edited = (run / "scores.csv").read_bytes()
    second = run_app("study=toy", "scale=smoke", f"hydra.run.dir={run}", cwd=tmp_path)
    assert second.returncode == 0, second.stderr[-3000:]
    log = (run / "study.log").read_text()
    assert f"{run} held an earlier run's outputs: removed (figures/sigma_heatmap.png, " \
           "figures/verdicts.png, recording.rrd, report.md, results.csv)" in log
    assert "kept, changed since it wrote them (scores.csv)" in log
    assert not (run / "figures" / "verdicts.png").exists()  # validate's, stale
    assert (run / "figures" / "fig1b_sigma.png").is_file()  # toy's
    assert (run / "scores.csv").read_bytes() == edited
    for name, data in mine.items():
        if name != "report.md":
            assert (run / name).read_bytes() == data, name
    assert (run / "report.orig.md").read_text() == "# my notes\n"
    assert not list(run.glob("*.orig-2.*"))  # the first run's report was removed, not kept
    assert "## toy (smoke)" in (run / "report.md").read_text()
    assert pd.read_csv(run / "results.csv")["quantity"].str.startswith("rms/").any()


def test_a_record_removes_nothing_outside_its_folder(tmp_path):
    outside = tmp_path / "outside.txt"
    outside.write_text("keep")
    run = tmp_path / "run"
    run.mkdir()
    (run / "link").symlink_to(tmp_path)
    info = outside.stat()
    names = ["../outside.txt", str(outside), "link/outside.txt", "link/../outside.txt"]
    (run / runfolder.RECORD_NAME).write_text(json.dumps(
        {"files": {name: [info.st_size, info.st_mtime_ns] for name in names}}))
    runfolder.begin_outputs(run)
    runfolder.end_outputs(run)
    assert outside.read_text() == "keep"
    assert not (run / runfolder.RECORD_NAME).exists()


def test_a_damaged_record_removes_nothing(tmp_path, caplog):
    run = tmp_path / "run"
    run.mkdir()
    (run / "results.csv").write_text("mine")
    (run / runfolder.RECORD_NAME).write_text("{not json")
    with caplog.at_level(logging.WARNING, logger=runfolder.__name__):
        runfolder.begin_outputs(run)
    runfolder.end_outputs(run)
    assert (run / "results.csv").read_text() == "mine"
    assert any("unreadable" in r.getMessage() for r in caplog.records)


# ----------------------------------------------------------------------- 2. a full disk
@needs_mount
def test_a_full_disk_ends_the_run_at_once_with_one_error_line(styles, tmp_path):
    """Today's rerun ``save`` waits for good once its file sink fails; the run must end
    within seconds, exit status 1, no .part and no lock left on the disk."""
    disk = tmp_path / "disk"
    disk.mkdir()
    err = tmp_path / "stderr.txt"
    proc = in_namespace(
        f"mount -t tmpfs -o size=300k tmpfs {disk} || exit 99\n"
        f"timeout -s KILL 90 {sys.executable} -m studies study=validate scale=smoke "
        f"data.source={styles / 'demos'} hydra.run.dir={disk / 'run'} >/dev/null 2>{err}\n"
        "echo status=$?\n"
        f"find {disk} -name '*.part' -o -name {runfolder.LOCK_NAME}\n"
        f"ls {disk / 'run'}\n", cwd=tmp_path)
    out = proc.stdout.splitlines()
    stderr = err.read_text()
    assert out[0] == "status=1", (out, stderr[-3000:])  # 137: killed while it hung
    errors = [line for line in stderr.splitlines() if line.startswith("error:")]
    assert errors == [f"error: {disk / 'run' / 'recording.rrd'}: {NO_SPACE}; the run in "
                      f"{disk / 'run'} is incomplete (no results.csv)"]
    assert "Traceback" not in stderr
    assert "results.csv" not in out[1:]  # nothing half-written, no results.csv
    assert not [line for line in out if line.endswith(".part") or runfolder.LOCK_NAME in line]


def no_space(self, data):
    """``Path.write_bytes`` on a full disk: part of the data, then ENOSPC."""
    with open(self, "wb") as fh:
        fh.write(data[:100])
    raise OSError(errno.ENOSPC, NO_SPACE)


def test_a_recording_that_cannot_be_written_fails_at_once_naming_it(tmp_path, monkeypatch):
    path = tmp_path / "recording.rrd"
    recording = Recording(path, "t", "r", blueprint=rrb.Blueprint(series_view("s", "s")))
    recording.series("s/a", np.arange(50.0))
    monkeypatch.setattr(Path, "write_bytes", no_space)
    with pytest.raises(OSError) as raised:
        recording.close()
    assert raised.value.errno == errno.ENOSPC
    assert raised.value.filename == str(path)  # the file, not its temporary
    assert list(tmp_path.iterdir()) == []  # no .part left


def test_a_recording_written_from_memory_reads_back_whole(tmp_path):
    path = tmp_path / "r.rrd"
    with Recording(path, "t", "r", blueprint=rrb.Blueprint(series_view("s", "s"))) as rec:
        rec.series("s/a", np.arange(50.0))
        rec.series("s/b", np.arange(20.0))
    assert read_row_counts(path) == {"/__properties": 1, "/s/a": 50, "/s/b": 20}
    assert path.read_bytes()[-8:-4] == b"FOOT"  # the footer: not a "legacy" file
    assert [p.name for p in tmp_path.iterdir()] == ["r.rrd"]


def test_a_run_on_a_full_disk_is_an_output_error_naming_the_file(tmp_path, monkeypatch):
    """What the app prints as its one ``error:`` line (its OSError made an OutputError)."""
    monkeypatch.setattr(Path, "write_bytes", no_space)
    with pytest.raises(OutputError) as raised:
        run_inprocess(tmp_path, "toy")
    run = tmp_path / "run"
    assert str(raised.value) == (f"{run / 'recording.rrd'}: {NO_SPACE}; the run in {run} "
                                 "is incomplete (no results.csv)")
    assert not (run / "results.csv").exists() and not list(run.rglob("*.part"))


# ------------------------------------------------------------------ 3. a read-only cache
@needs_mount
def test_a_read_only_cache_dir_warns_before_the_work_and_the_run_goes_on(tmp_path):
    """An empty read-only cache: a warning before the simulation, then the same results;
    a filled one read-only: its entries are used."""
    cache, empty = tmp_path / "cache", tmp_path / "empty"
    empty.mkdir()
    study = f"{sys.executable} -m studies study=driving scale=smoke"
    proc = in_namespace(
        f"{study} cache_dir={cache} hydra.run.dir=run_writable >/dev/null 2>&1 || exit 98\n"
        f"mount --bind {empty} {empty} && mount -o remount,bind,ro {empty} || exit 99\n"
        f"mount --bind {cache} {cache} && mount -o remount,bind,ro {cache} || exit 99\n"
        f"{study} cache_dir={empty} hydra.run.dir=run_empty >empty.out 2>empty.err\n"
        "echo empty=$?\n"
        f"{study} cache_dir={cache} hydra.run.dir=run_filled >filled.out 2>filled.err\n"
        "echo filled=$?\n", cwd=tmp_path)
    assert proc.stdout.split() == ["empty=0", "filled=0"], (
        proc.stdout, proc.stderr, (tmp_path / "empty.err").read_text()[-3000:])
    out = (tmp_path / "empty.out").read_text()
    warning = (f"cache_dir={empty}: {empty} is on a read-only file system; the run goes on: "
               "entries already there are used, new ones are not stored")
    assert warning in out
    assert out.index(warning) < out.index("study driving at scale smoke")  # before the work
    assert "cached:" not in out
    filled = (tmp_path / "filled.out").read_text()
    assert "cache hit: driving_drive" in filled and "cached:" not in filled
    for name in ("empty", "filled"):
        assert "Traceback" not in (tmp_path / f"{name}.err").read_text()
        pd.testing.assert_frame_equal(
            pd.read_csv(tmp_path / f"run_{name}" / "results.csv"),
            pd.read_csv(tmp_path / "run_writable" / "results.csv"))


def test_a_cache_that_cannot_store_warns_once_and_returns_what_it_made(tmp_path, monkeypatch,
                                                                        caplog):
    tried = []

    @contextmanager
    def refused(path):
        tried.append(path)
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path.parent))
        yield  # pragma: no cover

    monkeypatch.setattr(cache_module, "atomic_dir", refused)
    cache, made = ArrayCache(tmp_path / "cache"), []

    def make():
        made.append(1)
        return {"y": np.arange(3.0)}

    with caplog.at_level(logging.WARNING, logger=cache_module.__name__):
        for seed in (1, 2):
            np.testing.assert_array_equal(cache.get_or_make("k", {"seed": seed}, make)["y"],
                                          np.arange(3.0))
    assert len(made) == 2 and len(tried) == 1  # stored never, tried once
    assert cache.read_only == f"{tmp_path / 'cache' / 'k'}: {os.strerror(errno.EACCES)}"
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "cannot store k" in warnings[0]
    assert "the run goes on without storing new entries" in warnings[0]


def test_a_read_only_cache_rebuilds_a_damaged_entry_in_memory(tmp_path, monkeypatch, caplog):
    cache = ArrayCache(tmp_path)
    cache.get_or_make("k", {"a": 1}, lambda: {"y": np.arange(3.0)})
    (cache.entry("k", {"a": 1}) / "arrays.npz").write_bytes(b"")

    def refused(src, dst):
        raise PermissionError(errno.EROFS, os.strerror(errno.EROFS), str(src))

    monkeypatch.setattr(cache_module.os, "rename", refused)
    cache.read_only = "read-only"
    with caplog.at_level(logging.WARNING, logger=cache_module.__name__):
        arrays = cache.get_or_make("k", {"a": 1}, lambda: {"y": np.arange(4.0)})
    assert arrays["y"].tolist() == [0.0, 1.0, 2.0, 3.0]
    assert any("cannot remove damaged entry" in r.getMessage() for r in caplog.records)


def test_the_cache_says_why_it_cannot_store_before_any_work(tmp_path, monkeypatch):
    assert ArrayCache(tmp_path / "new" / "cache").unwritable() is None
    (tmp_path / "plain").write_text("x")
    assert ArrayCache(tmp_path / "plain" / "cache").unwritable() == \
        f"{tmp_path / 'plain'} is a file, not a folder"
    monkeypatch.setattr(cache_module.os, "access", lambda path, mode: False)
    assert ArrayCache(tmp_path / "new").unwritable() in (
        f"{tmp_path} is not writable", f"{tmp_path} is on a read-only file system")


def test_a_run_with_an_unwritable_cache_warns_and_finishes(tmp_path, monkeypatch, caplog):
    """In-process, where no read-only mount can be made: the warning, then the results."""
    monkeypatch.setattr(ArrayCache, "unwritable", lambda self: f"{self.root} is not writable")
    with caplog.at_level(logging.WARNING):
        run = run_inprocess(tmp_path, "driving")
    assert (run / "results.csv").is_file()
    assert not (tmp_path / "cache").exists()  # nothing stored
    assert any(f"cache_dir={tmp_path / 'cache'}: {tmp_path / 'cache'} is not writable; the "
               "run goes on" in r.getMessage() for r in caplog.records)


def test_a_recording_opens_on_its_blueprint(tmp_path):
    """rerun's web viewer applies the default blueprint of a file that starts with the
    blueprint's store, as rerun's own ``save`` writes it (a file whose data came first,
    from a memory sink, opened on the viewer's own layout: seen with rrd_screenshot)."""
    import shutil
    import subprocess

    import rerun.blueprint as rrb

    from hmmskill.io.recording import Recording, series_view

    path = tmp_path / "r.rrd"
    with Recording(path, "hmmskill", "test", rrb.Blueprint(series_view("a", "A"))) as rec:
        rec.series("a/x", np.arange(10.0))
    rerun = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    env = dict(os.environ, XDG_CONFIG_HOME=str(tmp_path), XDG_DATA_HOME=str(tmp_path))
    text = subprocess.run([rerun, "rrd", "print", str(path)], capture_output=True,
                          text=True, env=env, timeout=120).stdout
    kinds = [line.strip().rstrip(",") for line in text.splitlines()
             if line.strip().rstrip(",") in ("Blueprint", "Recording")]
    assert kinds and kinds[0] == "Blueprint", kinds[:4]
    assert "make_default: true" in text
