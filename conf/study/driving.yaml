# Paper 000, sections 3-4: two synthetic drivers (oliver: sharp, stan: calm), their
# cascade-network models driving new roads in closed loop, and Table 2 (sigma).
defaults:
  - /schema/study@_here_: driving
  - /driving@_here_: world         # conf/driving/world.yaml: subjects, demonstrations, models
  - _self_

name: driving
drivers:
  oliver:
    hidden_units: ${scale:32,4}    # paper: 32 hidden units ...
    prev_states: 10                # ... and 10 previous states
  stan:
    hidden_units: ${scale:30,4}    # paper: 30 hidden units, 2 previous states
    prev_states: 2
n_boot: ${scale:1000,200}
bootstrap_block: null             # subsequences per bootstrap block; null: round(n^(1/3)), 1: independent
figure_seconds: 60
render_view: true
view_frames: ${scale:30,3}            # the driver's view, frames over the first figure_seconds
record_stride: ${scale:5,10}
