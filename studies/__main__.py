"""``python -m studies study=NAME [scale=smoke] [overrides]``; add ``--multirun`` to sweep."""

import hydra
from omegaconf import DictConfig

from studies.app import run_study
from studies.config import register

register()


@hydra.main(version_base="1.3", config_path="../conf", config_name="config")
def main(cfg: DictConfig) -> None:
    run_study(cfg)


if __name__ == "__main__":
    main()
