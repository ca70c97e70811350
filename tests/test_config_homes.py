"""One home for every value: the schemas' defaults are the papers' studies, the Python
API and the command line build the same config, and the YAML holds only the smoke
scale's sizes."""

import re
import subprocess
import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from studies._app.registry import STUDIES, all_studies, register
from studies._app.run import resolve

ROOT = Path(__file__).resolve().parents[1]


def composed(*overrides, hydra=False):
    register()
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides),
                       return_hydra_config=hydra)


@pytest.mark.parametrize("name", list(STUDIES))
def test_the_python_api_and_the_command_line_build_the_same_study(name):
    """``Schema()`` is what ``study=NAME`` runs: every field, nested ones too."""
    from_cli, _ = resolve(composed(f"study={name}"))
    from_api = all_studies()[name].schema()
    assert from_cli == from_api
    assert OmegaConf.to_container(OmegaConf.structured(from_cli)) == \
        OmegaConf.to_container(OmegaConf.structured(from_api))


@pytest.mark.parametrize("name", list(STUDIES))
def test_smoke_changes_only_sizes_and_the_config_shows_numbers(name):
    """scale=smoke overrides some sizes of the paper's study, nothing else: its keys all
    exist at paper scale, and the composed config holds values, not interpolations."""
    paper = OmegaConf.to_container(composed(f"study={name}").study)
    smoke = OmegaConf.to_container(composed(f"study={name}", "scale=smoke").study)
    assert "${" not in OmegaConf.to_yaml(smoke)

    def keys(d, prefix=""):
        return {k for key, v in d.items() for k in (
            keys(v, f"{prefix}{key}.") if isinstance(v, dict) and v else {prefix + key})}

    assert keys(smoke) == keys(paper)
    assert smoke != paper


def test_cfg_job_on_the_command_line_prints_what_the_api_composes():
    proc = subprocess.run([sys.executable, "-m", "studies", "study=driving", "scale=smoke",
                           "--cfg", "job"], capture_output=True, text=True, timeout=120,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    printed = OmegaConf.create(proc.stdout)
    assert OmegaConf.to_container(printed.study) == \
        OmegaConf.to_container(composed("study=driving", "scale=smoke").study)
    assert printed.study.drive_minutes == 1.0 and printed.study.hmm.n_iter == 8


def help_groups() -> list[tuple[str, list[str]]]:
    """The ``group=option|option`` pairs of ``--help``'s config groups section."""
    proc = subprocess.run([sys.executable, "-m", "studies", "--help"], capture_output=True,
                          text=True, timeout=120, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-2000:]
    section = proc.stdout.split("== Config groups ==")[1].split("\n\n")[0]
    return [(group, options.split("|")) for group, options in
            re.findall(r"^\s+([\w/]+)=(\S+)", section, re.MULTILINE)]


def test_every_group_help_lists_works_as_group_equals_option():
    groups = help_groups()
    assert [g for g, _ in groups] == ["study", "scale", "hydra/launcher"]
    for group, options in groups:
        if options == ["NAME"]:
            options = list(STUDIES)
        for option in options:
            cfg = composed(f"{group}={option}", hydra=group.startswith("hydra/"))
            if group == "study":
                assert cfg.study.name == option
            elif group == "scale":
                assert cfg.scale.name == option
            else:
                assert cfg.hydra.runtime.choices[group] == option
