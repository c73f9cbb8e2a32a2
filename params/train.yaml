# piaug train / piaug fit-kbm. Defaults live in piaug_nav/core/training/config.py (TrainConfig,
# FitKBMConfig); network sizes in piaug_nav/core/dynamics/network.py (see params/network.yaml).
# Sized for `make models` on 2 shared CPU cores (README "Training and evaluation").
train:
  ros__parameters:
    seed: 0
    horizon: 20                 # T = 2 s, as TartanDrive / the lab trained
    batch_size: 32              # global (split over --nproc processes)
    epochs: 12
    steps_per_epoch: 0          # 0 = one pass over B_D
    lr: 0.001                   # AdamW, cosine decay to min_lr after warm-up
    min_lr: 0.0001
    warmup_steps: 20
    weight_decay: 0.01          # AdamW, decoupled (issue 14: training that generalises)
    patience: 0                 # early stopping epochs (make models passes MODELS_PATIENCE)
    select: val_position        # validation metric that picks the kept epoch
    grad_clip: 100.0
    lambda_pi: 1.0              # weight of L_P for PINN; Vanilla uses 0
    lambda_pi_piaug: 0.5        # for PIAug: validation chose it over 1.0 (docs/results/eval/lambda_study_2026-12-25)
    loss_units: raw             # Eq. 2 norms in m, rad, m/s, rad/s (or normalised)
    aug_low: 2.5                # PIAug: s ~ U(2.5, 4) scales X_k's v and w (paper III-D)
    aug_high: 4.0
    max_speed: 3.0              # B_D: training sequences with mean |v| <= 3 m/s (paper V-A)
    train_stride: 1
    val_stride: 2
    stat_windows: 2000          # sequences sampled for normalisation and loss scales
    threads: 1                  # per process (fastest on 2 shared cores); 0 = cores / processes
    kbm_model: models/kbm.pt    # KBM of L_P (piaug fit-kbm); '' = the kbm.* values below
fit_kbm:
  ros__parameters:
    horizon: 20                 # steps per fitted rollout
    stride: 10
    iterations: 200
    init_params: params/kbm.yaml  # start from the lab's constants
