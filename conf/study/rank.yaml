# @package _global_
# Paper 001 on your own files: rank recorded operations by most likely performance.
#   hmmskill study=rank data.source='operations/*.csv' \
#       data.labels=labels.csv 'data.good=[smooth]'
# The default source is the operations of `python -m hmmskill.examples examples`.
# Every value is the schema's default (studies/own_data/: RankStudy, RankData).
defaults:
  - /schema/study@study: rank
  - /schema/data@data: rank
  - optional /scale/rank@study: ${scale}
  - _self_

study:
  name: rank
