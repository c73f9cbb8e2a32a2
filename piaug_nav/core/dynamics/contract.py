"""The model-file contract (docs/conventions.md): shapes shared by every dynamics model file.

- ``encode(state [B,16], image [B,3,128,128], maps [B,7,64,64]) -> context [B,Z]``
- ``rollout(context [B,Z], state [B,16], actions [K,T,2]) -> states [K,T,16]``, B in {1, K}
- attributes ``dt: float``, ``method: str``, ``model_name: str``, ``metadata: str`` (JSON)
"""

from torch import Tensor

IMAGE_SHAPE = (3, 128, 128)  # FPV RGB in [0, 1]
MAPS_SHAPE = (7, 64, 64)  # local RGB map (3) + height min, max, mean, std (4)
METHODS = ('kbm', 'vanilla', 'pinn', 'piaug')
ATTRIBUTES = ('dt', 'method', 'model_name', 'metadata')


def check_rollout(context: Tensor, state: Tensor, actions: Tensor) -> int:
    """Return K after checking the rollout shapes; raise ValueError naming the wrong one."""
    # literals, not state.STATE_DIM/ACTION_DIM: TorchScript cannot read module globals
    if actions.dim() != 3 or actions.shape[2] != 2:
        raise ValueError('rollout: actions must be [K, T, 2]')
    k = actions.shape[0]
    if state.dim() != 2 or state.shape[1] != 16:
        raise ValueError('rollout: state must be [B, 16]')
    if context.dim() != 2:
        raise ValueError('rollout: context must be [B, Z]')
    b = state.shape[0]
    if b != context.shape[0] or (b != 1 and b != k):
        raise ValueError('rollout: context and state batch must both be 1 or K')
    return k
