# Stan: calm, smooth, continuous steering and a proportional pedal.
# Every parameter of the synthetic driver (hmmskill/worlds/driving/drivers.py,
# DriverParams; SI units: s, m, rad, N, m/s, m/s^2).
steering_mode: continuous
pedal_mode: proportional
reaction_delay: 0.2
steer_lag: 0.15
pedal_lag: 0.4
far_time: 1.6
far_min: 15.0
near_time: 0.35
near_min: 6.0
near_gain: 0.03
wheelbase: 2.8
understeer: 0.0035
cruise_speed: 22.0
a_lat_max: 2.5
decel_plan: 1.5
speed_gain: 750.0
throttle_max: 2500.0
brake_max: 3000.0
speed_hysteresis: 1.0
dead_band: 0.006
correction_time: 0.1
refractory: 0.25
noise_base_steer: 0.001
noise_gain_steer: 0.03
noise_base_pedal: 30.0
noise_gain_pedal: 0.05
noise_time: 1.0
