# Oliver: sharp, discontinuous corrections (intermittent steering with a dead band and
# ballistic corrections), bang-bang pedal; harder to learn.
# Every parameter of the synthetic driver (hmmskill/worlds/driving/drivers.py,
# DriverParams; SI units: s, m, rad, N, m/s, m/s^2).
steering_mode: intermittent
pedal_mode: bang_bang
reaction_delay: 0.2
steer_lag: 0.05
pedal_lag: 0.1
far_time: 1.2
far_min: 15.0
near_time: 0.35
near_min: 6.0
near_gain: 0.03
wheelbase: 2.8
understeer: 0.0035
cruise_speed: 27.0
a_lat_max: 3.5
decel_plan: 3.0
speed_gain: 750.0
throttle_max: 4000.0
brake_max: 6000.0
speed_hysteresis: 1.5
dead_band: 0.004
correction_time: 0.1
refractory: 0.3
noise_base_steer: 0.002
noise_gain_steer: 0.15
noise_base_pedal: 100.0
noise_gain_pedal: 0.1
noise_time: 0.0
