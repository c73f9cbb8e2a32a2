"""Critics: small pure functions adding into one (K,) cost, chosen and weighted by name.

Each critic is ``critic(rollout, scene, cfg) -> Tensor (K,)``; ``evaluate`` applies Nav2's
single ``(weight * cost) ** power`` and sums. State layout (docs/conventions.md): p = [0:3],
r6 = [3:9] (r00, r01, r10, r11, r20, r21), v_body = [9:12], w_body = [12:15], delta = [15].
"""

import math
from typing import Callable, Dict, List, NamedTuple, Optional, Tuple

import torch
from torch import Tensor

from piaug_nav.core.control import config as cc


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
    """What the critics score against: the next waypoints, the latest costmap, a speed cap."""

    waypoints: Tensor  # (M, 2) waypoints from the one being pursued on, M >= 1
    radius: Tensor  # (M,) goal radius of each
    costmap: Optional[CostGrid]
    # m/s: the speed critic's limit and target are at most this (the missed-goal watchdog,
    # config.MissConfig); inf = the configured ones
    speed_limit: float = math.inf


def component(states: Tensor, i: int) -> Tensor:
    """Return state component ``i`` of (K, T, 16) rollouts as a time-major (T, K) view.

    The KBM file's rollouts are views of (16, T, K) memory, so this is a contiguous block
    there; every critic computes on (T, K), reducing over the horizon (dim 0) last.
    """
    return states[..., i].transpose(0, 1)


def _unit(c: Tensor, s: Tensor) -> Tuple[Tensor, Tensor]:
    """Return (c, s) scaled to unit length: cos and sin of the yaw from (r00, r10).

    (r00, r10) of a network state is the body x axis in the world: (cos, sin)(yaw) cos pitch.
    """
    inv = torch.rsqrt(torch.addcmul(c * c, s, s).clamp_min(1e-18))
    return c * inv, s * inv


def _progress(dist: Callable[[int], Tensor], m_len: int, radius: Tensor
              ) -> Tuple[Tensor, Tensor, List[Tensor]]:
    """
    Walk the horizon over time-major distances (T, K) ``dist(m)`` to the next M waypoints.

    Waypoint m is pursued from the step after m - 1 was reached through the first step
    inside its radius; the loop runs over the M waypoints, not the T steps, and stops when
    no sample reached the last one (the rest then contributes nothing). The first step is
    the minimum of a key that is the step index where allowed and >= T elsewhere; the summed
    distance over the steps pursued comes from prefix sums.
    :return: the waypoint pursued at the end (K,) (M = all reached), the summed distance to
        the pursued one (K,) and the final-step distances (K,) to the waypoints looked at
    """
    d = dist(0)
    t_len, k = d.shape
    steps = torch.arange(t_len, dtype=d.dtype, device=d.device)[:, None]  # (T, 1)
    # prefix[i] = sum of the first i steps: a (T + 1, T) strictly lower-triangular product
    i = torch.arange(t_len + 1, device=d.device)[:, None]
    prefix_matrix = (i > torch.arange(t_len, device=d.device)).to(d.dtype)
    start = d.new_zeros(k)
    pursued = torch.zeros(k, dtype=torch.long, device=d.device)
    running = d.new_zeros(k)
    never = torch.full_like(start, float(t_len))
    last = []
    for m in range(m_len):
        d = d if m == 0 else dist(m)
        last.append(d[-1])
        # 0 where the step is inside the radius and not before start, >= 1 elsewhere
        blocked = (start - steps).clamp_(0.0, 1.0).add_(torch.sign(d - radius[m])).add_(1.0)
        first = torch.add(steps, blocked, alpha=float(t_len)).amin(0)
        reached = first < t_len
        first = torch.where(reached, first, never)
        prefix = torch.mm(prefix_matrix, d)  # (T + 1, K)
        end = first.clamp(max=t_len - 1).long() + 1
        running = running + (prefix.gather(0, end[None])
                             - prefix.gather(0, start.long()[None]))[0]
        pursued = pursued + reached.long()
        start = torch.where(reached, first + 1, never)
        if not bool(reached.any()):
            break
    return pursued, running, last


def waypoint_cost(r: Rollout, scene: Scene, cfg: cc.WaypointCost) -> Tensor:
    """Cost-to-go through the next waypoints: reaching one inside its radius moves on."""
    wps = scene.waypoints[:cfg.lookahead]
    x, y = component(r.states, 0), component(r.states, 1)  # (T, K)

    def dist(m: int) -> Tensor:  # one (T, K) block per waypoint, when needed: stays in cache
        dx, dy = x - wps[m, 0], y - wps[m, 1]
        return torch.addcmul(dx * dx, dy, dy).sqrt_()
    m = wps.shape[0]
    pursued, running, last = _progress(dist, m, scene.radius[:cfg.lookahead])
    legs = torch.cat([(wps[1:] - wps[:-1]).norm(dim=-1), wps.new_zeros(1)])
    remaining = legs.flip(0).cumsum(0).flip(0)  # path length from waypoint j to the last
    j = pursued.clamp(max=len(last) - 1)  # pursued <= the waypoints looked at
    if cfg.turning_radius > 0:
        c, s = _unit(component(r.states, 3)[-1], component(r.states, 5)[-1])
        goal = wps[j]  # (K, 2): the pursued waypoint of each sample
        final = dubins_to_point(x[-1], y[-1], c, s, goal[:, 0], goal[:, 1], cfg.turning_radius)
    else:
        final = torch.stack(last).gather(0, j[None])[0]
    to_go = torch.where(pursued < m, final + remaining[j], torch.zeros_like(running))
    return to_go + cfg.running_weight * running / x.shape[0]


# rad: a rotation to the tangent this close below zero is zero (float rounding, see below)
DEAD_AHEAD = 1e-5


def dubins_to_point(x: Tensor, y: Tensor, c: Tensor, s: Tensor, gx: Tensor, gy: Tensor,
                    radius: float) -> Tensor:
    """
    Return the length of a shortest forward path of turning radius ``radius`` to a point.

    From poses (x, y, heading (c, s) = (cos, sin)) to points (gx, gy), all (...); free final
    heading (a Dubins path to a point: Bui, Soueres, Boissonnat and Laumond 1994, paths CS
    or CC). In the body frame mirrored so that the goal is on the left, the shorter of:

    - CS: a turn (left, or right: away from the goal) until the point is dead ahead, then
      straight on (arc + tangent); a turn has none while the point lies inside its circle;
    - CC, for a point inside the left circle: right by the least angle that puts the point
      on the new left circle, then left to it (``_right_then_left``).

    With CS alone (before 2026-12-25) a point inside the left circle cost the right turn
    round until it is dead ahead, about a full circle: tightening a turn round a goal cost
    more than widening it, and MPPI orbited a goal it could have turned in to (issue 15's
    from-rest case with the make-models PIAug).
    """
    dx, dy = gx - x, gy - y
    ahead, side = c * dx + s * dy, (c * dy - s * dx).abs()  # goal in the body frame, mirrored
    best = torch.full_like(ahead, math.inf)
    for sign in (1.0, -1.0):  # +1: turn towards the goal's side; -1: away from it
        oy = sign * side - radius  # goal relative to the turning circle's centre (0, radius)
        centre = torch.hypot(ahead, oy)
        tangent = (centre * centre - radius * radius).clamp_min(0.0).sqrt()
        touch = torch.atan2(oy, ahead) - torch.acos((radius / centre).clamp(max=1.0))
        turn = touch + 0.5 * math.pi  # the rotation to the tangent point, modulo 2 pi
        # a goal dead ahead needs none, but rounding can leave -1e-16 (-1e-7 in float32),
        # which the modulo would make a full circle (+2 pi r)
        turn = torch.where((turn < 0) & (turn > -DEAD_AHEAD), torch.zeros_like(turn), turn)
        arc = torch.remainder(turn, 2 * math.pi) * radius
        length = torch.where(centre >= radius, arc + tangent, torch.full_like(arc, math.inf))
        best = torch.minimum(best, length)
    return torch.minimum(best, _right_then_left(ahead, side, radius))


def _right_then_left(ahead: Tensor, side: Tensor, r: float) -> Tensor:
    """Return the CC path's length of ``dubins_to_point`` (inf outside the left circle).

    After a right turn by alpha the left circle's centre is C' = (2 r sin a, r (2 cos a - 1)),
    on the circle of radius 2 r round the right centre (0, -r). The least alpha that puts the
    goal on the new left circle (|C' - goal| = r) comes from the law of cosines in the
    triangle right centre, C', goal; then the left arc from the vehicle to the goal.
    """
    inside = torch.hypot(ahead, side - r) < r
    ex, ey = ahead, side + r  # goal from the right centre
    e = torch.hypot(ex, ey).clamp_min(1e-9)
    cos_h = (3.0 * r * r + e * e) / (4.0 * r * e)
    alpha = (0.5 * math.pi - torch.atan2(ey, ex) + torch.acos(cos_h.clamp(-1.0, 1.0)))
    alpha = alpha.clamp_min(0.0)
    sa, ca = torch.sin(alpha), torch.cos(alpha)
    cx, cy = 2.0 * r * sa, r * (2.0 * ca - 1.0)
    start = torch.atan2(-ca, -sa)  # the vehicle, seen from C' (after the right turn)
    beta = torch.remainder(torch.atan2(side - cy, ahead - cx) - start, 2 * math.pi)
    return torch.where(inside, r * (alpha + beta), torch.full_like(ahead, math.inf))


def costmap_cost(r: Rollout, scene: Scene, cfg: cc.CostmapCost) -> Tensor:
    """Sum over the horizon of the footprint's cell costs; a lethal cell costs the penalty.

    Lethal is a constraint: one lethal footprint point outweighs any sum of ordinary cells.
    """
    grid = scene.costmap
    if grid is None:
        return r.states.new_zeros(r.states.shape[0])
    lookup = footprint_grid(grid, cfg, cost=True)
    return sum(_lookup(lookup, index).sum(0) for index in _cell_index(r.states, grid, cfg))


def footprint_cells(states: Tensor, grid: CostGrid, cfg: cc.CostmapCost) -> Tensor:
    """Return the highest costmap value (-1 unknown) under each footprint circle (K, T, F)."""
    lookup = footprint_grid(grid, cfg, cost=False)
    return torch.stack([_lookup(lookup, index) for index in _cell_index(states, grid, cfg)],
                       dim=-1).transpose(0, 1)


def _lookup(grid: Tensor, index: Tensor) -> Tensor:
    """Return the values of a (H, W) grid at flat int indices of any shape."""
    return grid.reshape(-1).index_select(0, index.reshape(-1)).view(index.shape)


_FOOTPRINT_CACHE: Dict[tuple, Tuple[Tensor, Optional[int], Tensor]] = {}


def footprint_grid(grid: CostGrid, cfg: cc.CostmapCost, cost: bool) -> Tensor:
    """
    Return the padded, footprint-max-filtered grid of per-cell costs (``cost``) or of cells.

    Costs: lethal -> lethal_penalty, known -> value / 100, unknown -> unknown_cost; the
    border reads unknown_cost (cells: -1). Cached per costmap tensor (held, so that its
    memory cannot be reused by another) and its in-place version: the critic and the
    validation of one control step, and steps between costmap updates, share it. When
    that cost of a cell never decreases as its value grows (``unknown_cost <= 0`` and
    ``lethal_penalty >= lethal_threshold / 100``: the defaults), the max of the costs is the
    cost of the max, so the cost grid is made from the filtered cells grid, not filtered again.
    """
    c = grid.cells
    key = (cost, float(grid.resolution), cfg.footprint_radius, cfg.lethal_threshold,
           cfg.lethal_penalty, cfg.unknown_cost)
    version = None if c.is_inference() else c._version  # inference tensors have none
    hit = _FOOTPRINT_CACHE.get(key)
    if hit is not None and hit[0] is c and version is not None and hit[1] == version:
        return hit[2]
    if cost and cfg.unknown_cost <= 0.0 and cfg.lethal_penalty >= cfg.lethal_threshold / 100:
        out = _cell_costs(footprint_grid(grid, cfg, cost=False), cfg)
    elif cost:
        out = _footprint_grid(_cell_costs(c, cfg), grid.resolution, cfg, cfg.unknown_cost)
    else:
        out = _footprint_grid(c, grid.resolution, cfg, -1.0)
    if version is not None:
        if len(_FOOTPRINT_CACHE) > 8:
            _FOOTPRINT_CACHE.clear()
        _FOOTPRINT_CACHE[key] = (c, version, out)
    return out


def _cell_costs(c: Tensor, cfg: cc.CostmapCost) -> Tensor:
    """Return each cell's cost: lethal -> lethal_penalty, known -> value / 100, else unknown."""
    return torch.where(c >= 0, c / 100.0, cfg.unknown_cost).masked_fill_(
        c >= cfg.lethal_threshold, cfg.lethal_penalty)


def _footprint_grid(cells: Tensor, resolution: float, cfg: cc.CostmapCost,
                    fill: float) -> Tensor:
    """Return the cells max-filtered over a footprint circle, with a border of ``fill``.

    The filter is the square of side 2 r + 1 cells around each cell (r = the circle radius in
    cells), so it is conservative; the border (outside the grid) reads ``fill``.
    """
    r = int(round(cfg.footprint_radius / resolution))
    if r > 0:  # separable: a 1-D max along each axis, the grid padded once with -inf
        cells = torch.nn.functional.pad(cells, (r, r, r, r), value=-math.inf)
        cells = _running_max(_running_max(cells, r, 0), r, 1)
    return torch.nn.functional.pad(cells, (1, 1, 1, 1), value=fill).contiguous()


def _running_max(x: Tensor, r: int, dim: int) -> Tensor:
    """Return the max over each 2 r + 1 entries along ``dim``, which is 2 r longer than out.

    By doubling (van Herk's idea in log steps): after k steps entry i holds the max of the
    2^k entries from i, and two such windows cover any width, so a width of 2 r + 1 costs
    about log2(2 r) passes, not 2 r + 1. Slices along ``dim`` keep rows contiguous. What it
    changed for a 1900 x 1900 costmap at 0.021 m (r = 43), on the node:
    ``python tools/bench_hostile.py --large-grid`` (docs/results/hostile_bench_2026-12-24.md).
    """
    n, width = x.shape[dim] - 2 * r, 2 * r + 1
    m, w = x, 1
    while 2 * w <= width:
        size = m.shape[dim] - w
        m = torch.maximum(m.narrow(dim, 0, size), m.narrow(dim, w, size))
        w *= 2
    return torch.maximum(m.narrow(dim, 0, n), m.narrow(dim, width - w, n))


def _cell_index(states: Tensor, grid: CostGrid, cfg: cc.CostmapCost) -> List[Tensor]:
    """Return flat int indices (T, K) into the padded grid of each footprint circle's centre.

    Outside the grid (and for non-finite poses) the index is that of the border.
    """
    c, s = _unit(component(states, 3), component(states, 5))
    h, w = grid.cells.shape
    inv = 1.0 / grid.resolution
    # +1: the padded grid's border is row and column 0; clamp + truncation = floor here
    x = (component(states, 0) - grid.origin[0]).mul_(inv).add_(1.0)
    y = (component(states, 1) - grid.origin[1]).mul_(inv).add_(1.0)
    x, y = x.nan_to_num_(0.0), y.nan_to_num_(0.0)  # inf is clamped below
    c, s = c.nan_to_num_(0.0), s.nan_to_num_(0.0)
    out = []
    for offset in cfg.footprint_x:  # one (T, K) block per circle: stays in cache
        col = torch.add(x, c, alpha=offset * inv).clamp_(0.0, w + 1.0).int()
        row = torch.add(y, s, alpha=offset * inv).clamp_(0.0, h + 1.0).int()
        out.append(row.mul_(w + 2).add_(col))
    return out


def speed_targets(cfg: cc.SpeedCost, speed_limit: float) -> Tuple[float, float]:
    """Return (target, limit) of the speed critic: the configured ones, at most ``speed_limit``."""
    limit = min(cfg.limit, speed_limit)
    return min(cfg.target, limit), limit


def speed_cost(r: Rollout, scene: Scene, cfg: cc.SpeedCost) -> Tensor:
    """Squared distance to the target speed plus a stiff penalty above the limit."""
    v = component(r.states, 9)
    target, limit = speed_targets(cfg, scene.speed_limit)
    over = torch.relu(v.abs() - limit)
    err = v - target
    return (cfg.target_weight * err * err + cfg.limit_weight * over * over).mean(0)


def smoothness_cost(r: Rollout, scene: Scene, cfg: cc.SmoothnessCost) -> Tensor:
    """Weighted squared action changes, including the step from the last command sent."""
    a = r.actions.permute(2, 1, 0)  # (2, T, K)
    first = a[:, 0] - r.prev_action[:, None]  # (2, K)
    du = a[:, 1:] - a[:, :-1]
    w = torch.tensor([cfg.throttle, cfg.steer], dtype=a.dtype, device=a.device)
    return torch.mv((du * du).sum(1).add_(first * first).t(), w)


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
        with torch.profiler.record_function(f'mppi.critic.{name}'):
            cost = (ccfg.weight * CRITICS[name](r, scene, ccfg)).pow(ccfg.power)
        if breakdown is not None:
            breakdown[name] = cost
        total = total + cost
    return total
