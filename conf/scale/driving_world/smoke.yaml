# The driving world (studies.driving.settings.DrivingSettings) at smoke scale
drive_minutes: 1.0
train_samples: 2000
cascade:
  n_candidates: 2
  candidate_epochs: 30
validation_minutes: 0.5
validation_roads: 2
subsequence: 40
encoder:
  n_levels: 16
hmm:
  n_iter: 8
