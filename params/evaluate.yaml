# piaug evaluate (defaults in piaug_nav/core/evaluation/evaluate.py, EvaluateConfig).
evaluate:
  ros__parameters:
    horizons: [20, 50]    # T = 2 s (the training horizon) and 5 s (the controller's)
    stride: 2             # steps between sequence starts
    split: all            # the whole (held-out) dataset
    batch: 128            # sequences per rollout call
    threads: 1            # torch threads (1 is fastest on 2 shared cores)
