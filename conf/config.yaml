# hmmskill studies: python -m studies study=NAME scale=paper|smoke [overrides]
defaults:
  - config_schema
  - study: toy
  - scale: paper
  - _self_

seed: 0
cache_dir: outputs/cache
use_cache: true

hydra:
  job:
    name: study
    chdir: false
  run:
    dir: outputs/runs/${now:%Y-%m-%d_%H-%M-%S}_${study.name}_${scale.name}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}_${study.name}
  callbacks:
    report:
      _target_: studies.report.ReportCallback
