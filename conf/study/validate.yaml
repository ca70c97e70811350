# @package _global_
# Paper 000 on your own files: sigma of each comparison set against the source set.
#   hmmskill study=validate data.source='demos/*.csv' \
#       +data.compare.policy='rollouts/*.csv' +data.compare.other='other/*.csv'
# Comparison sets are named by you, so each is added with a leading + (Hydra's "new
# key"). The default source is the demos of `python -m hmmskill.examples examples`.
# Every value is the schema's default (studies/own_data/: ValidateStudy, CompareData).
defaults:
  - /schema/study@study: validate
  - /schema/data@data: validate
  - optional /scale/validate@study: ${scale}
  - _self_

study:
  name: validate
