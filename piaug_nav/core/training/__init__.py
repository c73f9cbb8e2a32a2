"""Training of the PIAug network: Vanilla (L_D), PINN and PIAug (L_D + lambda_PI L_P).

``config.TrainConfig`` holds every setting; ``losses`` the paper's Eq. 2 and the III-D
augmentation as pure functions; ``train.train(cfg)`` the loop (single process or torchrun
data-parallel, ``ddp``).
"""
