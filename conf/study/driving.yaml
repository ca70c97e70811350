# Paper 000, sections 3-4: two synthetic drivers (oliver: sharp, stan: calm), their
# cascade-network models driving new roads in closed loop, and Table 2 (sigma). Every
# value is the schema's default (studies/driving/: DrivingStudy, DrivingSettings).
defaults:
  - /schema/study@_here_: driving
  - optional /scale/driving_world@_here_: ${scale}
  - optional /scale/driving_models@_here_: ${scale}
  - optional /scale/driving@_here_: ${scale}
  - _self_

name: driving
