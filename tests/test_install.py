"""Issue 13, "An app that installs": the wheel, in a fresh venv, runs a study.

The wheel is built from a copy of the working tree (so nothing is written into the
repository) and installed without its dependencies into a new venv, which finds them
in this environment's site-packages through a ``.pth`` line: nothing is downloaded
but the build backend (setuptools, from the package registry, cached by pip).
"""

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SKIP = shutil.ignore_patterns(".git", ".venv", "outputs", "build", "dist", "*.egg-info",
                              "__pycache__", ".pytest_cache", ".hypothesis", "examples")


def run(*args, **kwargs):
    kwargs.setdefault("timeout", 300)
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, check=False,
                          **kwargs)


def build_wheel(tmp: Path) -> Path:
    source = tmp / "source"
    shutil.copytree(ROOT, source, ignore=SKIP, symlinks=True)
    proc = run(sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", tmp / "dist",
               source)
    if proc.returncode != 0:
        if "Could not find a version" in proc.stderr or "network" in proc.stderr.lower():
            pytest.skip(f"no build backend from the registry: {proc.stderr[-300:]}")
        raise AssertionError(proc.stderr[-3000:])
    (wheel,) = (tmp / "dist").glob("hmmskill-*.whl")
    return wheel


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(bin folder, environment) of a fresh venv holding only the built wheel."""
    tmp = tmp_path_factory.mktemp("install")
    wheel = build_wheel(tmp)
    venv = tmp / "venv"
    assert run(sys.executable, "-m", "venv", "--without-pip", venv).returncode == 0
    python = venv / "bin" / "python"
    site = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"
                    ).stdout.strip())
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    proc = run(sys.executable, "-m", "pip", "--python", python, "install", "-q",
               "--no-deps", "--no-index", wheel)
    assert proc.returncode == 0, proc.stderr[-3000:]
    home = tmp / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV"))}
    env.update(PATH=f"{venv / 'bin'}{os.pathsep}{env.get('PATH', '')}", HOME=str(home),
               MUJOCO_GL="egl", HYDRA_FULL_ERROR="0", XDG_CONFIG_HOME=str(home / ".config"),
               XDG_DATA_HOME=str(home / ".data"))
    return venv / "bin", env, tmp


def test_the_wheel_holds_the_configs_and_the_command(installed):
    bin_dir, env, tmp = installed
    where = run(bin_dir / "python", "-c", "import studies, hmmskill; "
                "print(studies.__file__); print(hmmskill.__file__)", env=env, cwd=tmp)
    assert where.returncode == 0, where.stderr[-2000:]
    for line in where.stdout.split():
        assert line.startswith(str(tmp / "venv")), where.stdout  # not the repository's
    conf = Path(where.stdout.split()[0]).parent / "conf"
    assert not conf.is_symlink()

    def configs(folder):
        return sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*.yaml"))

    assert configs(conf) == configs(ROOT / "conf") and "study/toy.yaml" in configs(conf)
    assert (bin_dir / "hmmskill").is_file()
    # the worlds' MJCF files are package data: the SM^2 arm's model builds from the wheel
    assert (Path(where.stdout.split()[1]).parent / "worlds" / "sm2" / "arm.xml").is_file()
    arm = run(bin_dir / "python", "-c", "from hmmskill.worlds.sm2.arm import model_xml; "
              "import mujoco; print(mujoco.MjModel.from_xml_string(model_xml()).nu)",
              env=env, cwd=tmp)
    assert arm.returncode == 0 and int(arm.stdout.split()[-1]) > 7, arm.stderr[-2000:]


def test_hmmskill_runs_the_toy_study_from_the_wheel(installed):
    bin_dir, env, tmp = installed
    work = tmp / "work"
    work.mkdir()
    proc = run(bin_dir / "hmmskill", "study=toy", "scale=smoke", cwd=work, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    (run_dir,) = (work / "outputs" / "runs").iterdir()
    assert "_toy_smoke_" in run_dir.name  # outputs/runs/DATE_TIME_STUDY_SCALE_SUFFIX
    for name in ("results.csv", "report.md", "recording.rrd", "figures/fig1_trajectories.png"):
        assert (run_dir / name).is_file(), name
    assert "rms/model1" in (run_dir / "results.csv").read_text()


def test_help_lists_studies_scale_data_keys_and_outputs(installed):
    bin_dir, env, tmp = installed
    proc = run(bin_dir / "hmmskill", "--help", cwd=tmp, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = proc.stdout
    for study in (p.stem for p in (ROOT / "conf" / "study").glob("*.yaml")):
        assert f"\n  {study} " in text, study  # each study with a line of its own
    for key in ("scale=paper", "scale=smoke", "data.source=", "+data.compare.NAME=",
                "data.columns=", "data.time_column=", "data.labels=", "data.good=",
                "data.window_seconds=",
                "outputs/runs/", "outputs/multirun/", "results.csv", "recording.rrd"):
        assert key in text, key
    assert "powered by Hydra" not in text  # not Hydra's default template


def test_info_prints_each_line_once(installed):
    bin_dir, env, tmp = installed
    proc = run(bin_dir / "hmmskill", "--info", cwd=tmp, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = (proc.stdout + proc.stderr).splitlines()
    assert sum(line.startswith("Hydra 1.") for line in lines) == 1, lines[:5]
    assert len([x for x in lines if "Installed Hydra Plugins" in x]) == 1
    assert not any(line.startswith(("DEBUG:", "INFO:")) for line in lines), lines[:5]


def test_bash_tab_completion_as_hydra_documents_it(installed):
    _, env, tmp = installed  # hmmskill is found on the venv's PATH, as a user's shell would
    script = ('eval "$(hmmskill -sc install=bash)"\n'
              'complete -p hmmskill\n'
              'COMP_LINE="hmmskill study="; COMP_WORDS=(hmmskill study=); COMP_CWORD=1\n'
              'COMP_POINT=${#COMP_LINE}; hydra_bash_completion; echo "${COMPREPLY[@]}"\n'
              'COMP_LINE="hmmskill study=validate study.hmm.fl"\n'
              'COMP_WORDS=(hmmskill study=validate study.hmm.fl); COMP_CWORD=2\n'
              'COMP_POINT=${#COMP_LINE}; hydra_bash_completion; echo "${COMPREPLY[@]}"\n')
    proc = run("bash", "-c", script, cwd=tmp, env=env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    complete, studies, keys = proc.stdout.strip().splitlines()[-3:]
    assert "hydra_bash_completion" in complete and complete.endswith("hmmskill")
    assert {"study=toy", "study=validate", "study=sm2_joint"} <= set(studies.split())
    assert "study.hmm.floor=" in keys.split()
