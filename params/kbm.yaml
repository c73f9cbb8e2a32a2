# Extended KBM (paper Eq. 1) for the offline tools (piaug export, fit-kbm, train's init_params).
# Every constant and its source lives once in piaug_nav/core/dynamics/kbm.py (KBMConfig): the
# lab's fitted torch_mpc configs/old/kbm_50.yaml gravity-throttle KBM (TARTANDRIVE.md §3.2).
kbm:
  ros__parameters:
    steer_gain: -0.52     # delta_target = steer_gain * steer; the sign is uncertain: fit it
