# Sizes of the PIAug dynamics network for piaug export network. Every default lives once in
# piaug_nav/core/dynamics/network.py (NetworkConfig; TartanDrive: latent 128, GRU hidden 128).
network:
  ros__parameters:
    latent: 128                   # image and map encoder outputs: the capacity a user changes
    gru_hidden: 128               # GRU hidden = context size Z
