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


def heading(states: Tensor) -> Tuple[Tensor, Tensor]:
    """Return cos and sin (...) of the yaw of network states (..., 16), without atan2.

    (r00, r10) is the body x axis in the world: (cos yaw, sin yaw) * cos pitch.
    """
    c, s = states[..., 3], states[..., 5]
    norm = torch.hypot(c, s).clamp_min(1e-9)
    return c / norm, s / norm


def _progress(dist: Tensor, radius: Tensor) -> Tuple[Tensor, Tensor]:
    """
    Walk the horizon over distances (K, T, M) to the next M waypoints.

    Waypoint m is pursued from the step after m - 1 was reached through the first step
    inside its radius; the loop runs over the M waypoints, not the T steps.
    :return: the waypoint pursued at the end (K,) (M = all reached) and the summed distance
        to the pursued one (K,)
    """
    k, t_len, m_len = dist.shape
    steps = torch.arange(t_len, device=dist.device)
    start = torch.zeros(k, dtype=torch.long, device=dist.device)
    pursued = torch.zeros(k, dtype=torch.long, device=dist.device)
    running = dist.new_zeros(k)
    for m in range(m_len):
        d = dist[:, :, m]
        after = steps >= start[:, None]  # (K, T): steps while m is (or would be) pursued
        inside = (d < radius[m]) & after
        reached = inside.any(dim=1)
        first = torch.where(reached, inside.long().argmax(dim=1), torch.full_like(start, t_len))
        during = after & (steps <= first[:, None])
        running = running + (d * during).sum(dim=1)
        pursued = pursued + reached.long()
        start = torch.where(reached, first + 1, torch.full_like(start, t_len))
    return pursued, running


def waypoint_cost(r: Rollout, scene: Scene, cfg: cc.WaypointCost) -> Tensor:
    """Cost-to-go through the next waypoints: reaching one inside its radius moves on."""
    wps = scene.waypoints[:cfg.lookahead]
    dist = torch.hypot(r.states[..., 0, None] - wps[:, 0],
                       r.states[..., 1, None] - wps[:, 1])  # (K, T, M)
    pursued, running = _progress(dist, scene.radius[:cfg.lookahead])
    k = torch.arange(dist.shape[0], device=dist.device)
    m = wps.shape[0]
    legs = torch.cat([(wps[1:] - wps[:-1]).norm(dim=-1), wps.new_zeros(1)])
    remaining = legs.flip(0).cumsum(0).flip(0)  # path length from waypoint j to the last
    j = pursued.clamp(max=m - 1)
    to_go = torch.where(pursued < m, dist[k, -1, j] + remaining[j],
                        torch.zeros_like(running))
    return to_go + cfg.running_weight * running / dist.shape[1]


def costmap_cost(r: Rollout, scene: Scene, cfg: cc.CostmapCost) -> Tensor:
    """Sum over the horizon of the footprint's cell costs; a lethal cell costs the penalty.

    Lethal is a constraint: one lethal footprint point outweighs any sum of ordinary cells.
    """
    grid = scene.costmap
    if grid is None:
        return r.states.new_zeros(r.states.shape[0])
    c = grid.cells
    per_cell = torch.where(c >= cfg.lethal_threshold, torch.full_like(c, cfg.lethal_penalty),
                           torch.where(c >= 0, c / 100.0, torch.full_like(c, cfg.unknown_cost)))
    lookup = _footprint_grid(per_cell, grid.resolution, cfg, cfg.unknown_cost)
    return lookup.take(_cell_index(r.states, grid, cfg)).sum(dim=(1, 2))


def footprint_cells(states: Tensor, grid: CostGrid, cfg: cc.CostmapCost) -> Tensor:
    """Return the highest costmap value (-1 unknown) under each footprint circle (K, T, F)."""
    return _footprint_grid(grid.cells, grid.resolution, cfg, -1.0).take(
        _cell_index(states, grid, cfg))


def _footprint_grid(cells: Tensor, resolution: float, cfg: cc.CostmapCost,
                    fill: float) -> Tensor:
    """Return the cells max-filtered over a footprint circle, with a border of ``fill``.

    The filter is the square of side 2 r + 1 cells around each cell (r = the circle radius in
    cells), so it is conservative; the border (outside the grid) reads ``fill``.
    """
    r = int(round(cfg.footprint_radius / resolution))
    if r > 0:
        cells = torch.nn.functional.max_pool2d(cells[None, None], 2 * r + 1, 1, r)[0, 0]
    return torch.nn.functional.pad(cells, (1, 1, 1, 1), value=fill)


def _cell_index(states: Tensor, grid: CostGrid, cfg: cc.CostmapCost) -> Tensor:
    """Return flat indices (K, T, F) into the padded grid of each footprint circle's centre."""
    c, s = heading(states)
    bx = torch.tensor(cfg.footprint_x, dtype=states.dtype, device=states.device)  # (F,)
    h, w = grid.cells.shape
    inv = 1.0 / grid.resolution
    x = ((states[..., 0] - grid.origin[0]) * inv).unsqueeze(-1)
    y = ((states[..., 1] - grid.origin[1]) * inv).unsqueeze(-1)
    col = torch.addcmul(x, c.unsqueeze(-1), bx * inv).floor_().clamp_(-1, w) + 1
    row = torch.addcmul(y, s.unsqueeze(-1), bx * inv).floor_().clamp_(-1, h) + 1
    return (row * (w + 2) + col).long()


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
