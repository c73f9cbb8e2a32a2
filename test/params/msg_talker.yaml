msg_talker:
  ros__parameters:
    seed: 7
    period: 0.05
