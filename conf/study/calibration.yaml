# The error rate and power of validate's two-sample test and of its rivals, on pools of
# independent recordings of known processes (studies/sigma/calibration.py).
# Every value is the schema's default. One job per family:
#   hmmskill --multirun study=calibration \
#     'study.families=[reaches],[strokes],[toy],[examples],[oliver],[stan]' \
#     hydra/launcher=joblib
defaults:
  - /schema/study@_here_: calibration
  - optional /scale/driving_world@_here_: ${scale}
  - optional /scale/toy_world@toy: ${scale}
  - optional /scale/calibration@_here_: ${scale}
  - _self_

name: calibration
