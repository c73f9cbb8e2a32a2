# Sizes of the PIAug dynamics network (piaug_nav/core/dynamics/network.py, NetworkConfig holds the
# defaults; TartanDrive: latent 128, GRU hidden 128, action MLP 2 -> 16 -> 16).
network:
  ros__parameters:
    latent: 128                   # image and map encoder outputs
    gru_hidden: 128               # GRU hidden = context size Z
    action_hidden: 16             # action MLP 2 -> 16 -> 16
    state_hidden: 64              # state MLP 16 -> 64 -> 64
    conv_channels: [4, 8, 16, 32] # conv3x3 + ReLU + maxpool2 blocks
    decoder_hidden: 0             # 0 = linear readout (keeps NN_OPT near the bare-GRU floor)
    dt: 0.1                       # s
