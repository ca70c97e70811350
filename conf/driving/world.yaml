# The driving world that study=driving and study=model_selection share
# (studies/driving/data.py): the two subjects, their demonstrations, their models'
# training and choice, and the validating HMMs. Drives and models are cached, so the two
# studies reuse each other's when these settings agree.
defaults:
  - /driver@drivers.oliver.params: oliver   # conf/driver/oliver.yaml: every parameter
  - /driver@drivers.stan.params: stan       # conf/driver/stan.yaml
  - _self_

drive_minutes: ${scale:10.0,1.0}   # paper: about 10 min (30,000 samples) per subject
train_samples: ${scale:10000,2000} # paper: 10,000 samples drawn at random
# study.road.* (RoadSpec), study.car.* (CarSpec) and study.task.* (TaskSpec) default to
# the library's values; override any of them: study.road.lane_width=5 study.car.mass=1200
task:
  start_speed: [0.0, 1.0]          # every drive starts from rest, as a subject's does: the
                                   # models then see slow driving too (started at 12-16 m/s,
                                   # they had no data below ~10 m/s and some braked to a
                                   # standstill they could not leave)
  preview_spacing: 10.0            # the models' 15 preview points cover 150 m, and the
  curvature_points: 15             # drivers plan their speed from the same 150 m (15 x
                                   # 10 m of curvature): at 5 m / 200 m the drivers braked
                                   # for curves the models could not see yet, and the
                                   # models entered curves too fast (README, Results)
demonstrations:                    # the training drive is perturbed (DART; worlds/driving/perturb.py)
  stop_rate: 1.0                   # per minute: the car is stopped at once and held by the
                                   # brake (up to 6000 N) for 2 s; the driver then pulls away
  brake_stop_rate: 0.0             # >0: stops per minute of the driver's braking too
                                   # (measured at 3: no better; README, Results)
  surge_rate: 2.0                  # per minute: the throttle is held at 4000 N for 2 s
                                   # whatever the driver chooses; the labels show him
                                   # braking against it (without: Oliver's models braked
                                   # late and left the lane; README, Results)
dagger_iterations: 0               # >0: DAgger, the driver labels the model's states (an
                                   # upper bound: a person cannot label; off by default)
cascade:                           # CascadeNetwork settings (hmmskill/cascade.py)
  trainer: ndekf                   # the paper's node-decoupled EKF (adam: the alternative)
  n_candidates: ${scale:8,2}
  candidate_epochs: ${scale:100,30}
  ridge: 3.0e-3                    # closed-loop regularizer: at the library's 1e-6 the
                                   # models repeat their last command and drift (cascade.py)
command_noise: [0.0, 0.1]          # (delta, P): the training rows' previous command plus
                                   # noise of this times its spread, the label still the
                                   # driver's: without it a network copies its own small
                                   # pedal errors and slows to a stall; on the steering too
                                   # it left the lane more (README, Results)
model_candidates: ${scale:3,2}     # networks trained per driver (seeds); the first that is
validation_roads: ${scale:3,2}     # sound on every validation road (>= 0.8 of the driver's
validation_minutes: ${scale:5.0,0.5} # speed, <= 2 departures per 10 min) drives the test
committee: false                   # true: the candidates' mean output is one more
                                   # candidate (measured: no better; README, Results)
subsequence: ${scale:100,40}       # symbols per training subsequence (the paper gives none)
encoder:
  window: 16
  spectrum: power                  # paper 000: short-time FFT power spectral coefficients
  fft_mode: onesided
  layout: joined                   # {delta, P} spectra joined into one vector per window
  n_levels: ${scale:64,16}         # paper: 64 levels
hmm:
  n_states: 5
  topology: bakis
  n_iter: ${scale:30,8}
  floor: 1.0e-4
