"""Critics: small pure functions adding into one (K,) cost, chosen and weighted by name.

Each critic is ``critic(rollout, scene, cfg) -> Tensor (K,)``; ``evaluate`` applies Nav2's
single ``(weight * cost) ** power`` and sums. State layout (docs/conventions.md): p = [0:3],
r6 = [3:9] (r00, r01, r10, r11, r20, r21), v_body = [9:12], w_body = [12:15], delta = [15].
"""

from typing import Callable, Dict, NamedTuple, Optional, Tuple

import torch
from torch import Tensor

from piaug_nav.control import config as cc


class Rollout(NamedTuple):
    """Predicted states (K, T, 16) under actions (K, T, 2); prev_action (2,) was last sent."""

    states: Tensor
    actions: Tensor
    prev_action: Tensor


class CostGrid(NamedTuple):
    """A costmap as a tensor: cells (H, W) float (-1 unknown, 0..100), row = y, col = x."""

    cells: Tensor
    origin: Tensor  # (2,) world x, y of the corner of cell (0, 0); axes aligned with the world
    resolution: float


class Scene(NamedTuple):
    """What the critics score against: the next waypoints and the latest costmap."""

    waypoints: Tensor  # (M, 2) waypoints from the one being pursued on, M >= 1
    radius: Tensor  # (M,) goal radius of each
    costmap: Optional[CostGrid]


def poses(states: Tensor) -> Tuple[Tensor, Tensor]:
    """Return positions (..., 2) and yaw (...) of network states (..., 16)."""
    return states[..., 0:2], torch.atan2(states[..., 5], states[..., 3])


@torch.jit.script
def _progress(dist: Tensor, radius: Tensor) -> Tuple[Tensor, Tensor]:
    """
    Walk the horizon over distances (K, T, M) to the next M waypoints.

    :return: the waypoint pursued at the end (K,) (M = all reached) and the summed distance
        to the pursued one (K,)
    """
    k, t_len, m = dist.shape
    rows = torch.arange(k, device=dist.device)
    pursued = torch.zeros(k, dtype=torch.long, device=dist.device)
    running = torch.zeros(k, dtype=dist.dtype, device=dist.device)
    for t in range(t_len):
        j = pursued.clamp(max=m - 1)
        d = dist[rows, t, j]
        active = pursued < m
        running = running + torch.where(active, d, torch.zeros_like(d))
        pursued = pursued + ((d < radius[j]) & active).long()
    return pursued, running


def waypoint_cost(r: Rollout, scene: Scene, cfg: cc.WaypointCost) -> Tensor:
    """Cost-to-go through the next waypoints: reaching one inside its radius moves on."""
    xy, _ = poses(r.states)
    wps = scene.waypoints[:cfg.lookahead]
    dist = torch.cdist(xy, wps.unsqueeze(0).expand(xy.shape[0], -1, -1))  # (K, T, M)
    pursued, running = _progress(dist, scene.radius[:cfg.lookahead])
    k = torch.arange(xy.shape[0], device=xy.device)
    m = wps.shape[0]
    legs = torch.cat([(wps[1:] - wps[:-1]).norm(dim=-1), wps.new_zeros(1)])
    remaining = legs.flip(0).cumsum(0).flip(0)  # path length from waypoint j to the last
    j = pursued.clamp(max=m - 1)
    to_go = torch.where(pursued < m, dist[k, -1, j] + remaining[j],
                        torch.zeros_like(running))
    return to_go + cfg.running_weight * running / xy.shape[1]


def costmap_cost(r: Rollout, scene: Scene, cfg: cc.CostmapCost) -> Tensor:
    """Sum of footprint cell costs over the horizon; lethal cells add a constraint penalty."""
    grid = scene.costmap
    if grid is None:
        return r.states.new_zeros(r.states.shape[0])
    cells = footprint_cells(r.states, grid, cfg)  # (K, T, F) cell values, -1 outside
    lethal = (cells >= cfg.lethal_threshold).any(dim=(1, 2))
    known = torch.where(cells >= 0, cells / 100.0, torch.full_like(cells, cfg.unknown_cost))
    return known.clamp(max=1.0).sum(dim=(1, 2)) + cfg.lethal_penalty * lethal


def footprint_cells(states: Tensor, grid: CostGrid, cfg: cc.CostmapCost) -> Tensor:
    """Return the costmap value (-1 outside or unknown) under each footprint point."""
    xy, yaw = poses(states)
    fx = torch.tensor(cfg.footprint_x, dtype=xy.dtype, device=xy.device)
    fy = torch.tensor(cfg.footprint_y, dtype=xy.dtype, device=xy.device)
    bx, by = torch.meshgrid(fx, fy, indexing='ij')
    bx, by = bx.reshape(-1), by.reshape(-1)  # (F,)
    c, s = torch.cos(yaw)[..., None], torch.sin(yaw)[..., None]
    wx = xy[..., 0:1] + c * bx - s * by
    wy = xy[..., 1:2] + s * bx + c * by
    col = torch.floor((wx - grid.origin[0]) / grid.resolution).long()
    row = torch.floor((wy - grid.origin[1]) / grid.resolution).long()
    h, w = grid.cells.shape
    inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
    values = grid.cells[row.clamp(0, h - 1), col.clamp(0, w - 1)]
    return torch.where(inside, values, torch.full_like(values, -1.0))


def speed_cost(r: Rollout, scene: Scene, cfg: cc.SpeedCost) -> Tensor:
    """Squared distance to the target speed plus a stiff penalty above the limit."""
    v = r.states[..., 9]
    over = torch.relu(v.abs() - cfg.limit)
    return (cfg.target_weight * (v - cfg.target) ** 2 + cfg.limit_weight * over ** 2).mean(1)


def smoothness_cost(r: Rollout, scene: Scene, cfg: cc.SmoothnessCost) -> Tensor:
    """Weighted squared action changes, including the step from the last command sent."""
    prev = r.prev_action.expand(r.actions.shape[0], 1, 2)
    du = torch.diff(torch.cat([prev, r.actions], dim=1), dim=1)
    w = torch.tensor([cfg.throttle, cfg.steer], dtype=du.dtype, device=du.device)
    return (du ** 2 * w).sum(dim=(1, 2))


CRITICS: Dict[str, Callable] = {
    'waypoints': waypoint_cost,
    'costmap': costmap_cost,
    'speed': speed_cost,
    'smoothness': smoothness_cost,
}


def check_names(cfg: cc.CostConfig) -> None:
    """Raise ValueError for a critic name that is not in the registry."""
    unknown = [n for n in cfg.critics if n not in CRITICS]
    if unknown:
        raise ValueError(f'unknown critic(s) {unknown}; known: {sorted(CRITICS)}')


def evaluate(r: Rollout, scene: Scene, cfg: cc.CostConfig,
             breakdown: Optional[Dict[str, Tensor]] = None) -> Tensor:
    """Return the total cost (K,) of the chosen critics; fill ``breakdown`` if given."""
    total = r.states.new_zeros(r.states.shape[0])
    for name in cfg.critics:
        ccfg = getattr(cfg, name)
        cost = (ccfg.weight * CRITICS[name](r, scene, ccfg)).pow(ccfg.power)
        if breakdown is not None:
            breakdown[name] = cost
        total = total + cost
    return total
