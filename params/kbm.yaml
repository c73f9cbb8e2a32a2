# Extended KBM (paper Eq. 1) constants for the offline tools (piaug export, fit-kbm).
# Defaults live in piaug_nav/core/dynamics/kbm.py (KBMConfig): the lab's fitted torch_mpc
# configs/old/kbm_50.yaml gravity-throttle KBM, a_i = exp(p_i) (TARTANDRIVE.md §3.2).
kbm:
  ros__parameters:
    wheelbase: 3.0        # L, m
    k_throttle: 1.7621    # Kt = exp(0.5665), m/s^2 per unit throttle
    k_brake: 0.1234       # Kb = exp(-2.0924), 1/s
    k_friction: 0.2230    # Kf = exp(-1.5005), m/s^2
    k_gravity: 0.4521     # Kg = exp(-0.7938)
    k_steer: 0.9570       # Ks = exp(-0.044), 1/s
    steer_gain: -0.52     # delta_target = steer_gain * steer (sign uncertain: fit it)
    gravity: 9.81         # m/s^2
    dt: 0.1               # s
    max_steer: 0.52       # rad
    min_speed: -20.0      # m/s
    max_speed: 20.0       # m/s
