"""Controller configuration: one frozen dataclass per component, nested under the root.

Defaults are the lab's PIAug-era 50-step MPPI settings where they exist (TARTANDRIVE.md §3.2:
2048 samples, horizon 50, throttle/steer sigma 0.5/0.25) and stated choices elsewhere.
"""

import dataclasses
from typing import List, Tuple


MAX_SAMPLES = 1 << 20  # num_samples' upper bound (K x T x 16 float32 states: 3.4 GB at T = 50)


def _check_critic(section: str, cost, non_negative: Tuple[str, ...]) -> None:
    """Raise unless ``power`` > 0 and each of ``non_negative`` >= 0.

    A negative weight would reward what the critic penalises (a costmap weight below 0
    steers into obstacles), a power of 0 makes every cost 1.
    """
    bad = [n for n in non_negative if not getattr(cost, n) >= 0]
    if bad or not cost.power > 0:
        got = ', '.join(f'{n} {getattr(cost, n)}' for n in ('power',) + non_negative)
        raise ValueError(f'costs.{section}: power must be > 0 and {", ".join(non_negative)} '
                         f'>= 0, got {got}')


@dataclasses.dataclass(frozen=True)
class MPPIConfig:
    """The sampling optimizer (Williams et al. 2017, information-theoretic MPPI)."""

    num_samples: int = 2048
    horizon: int = 50  # steps of the model file's dt (mppi_node checks 1 / dt = control_rate)
    iterations: int = 1
    # lambda of the importance weights exp(-(c - c_min) / lambda); costs are O(metres).
    temperature: float = 0.3
    # gamma of the control-cost term gamma * lambda * sum_t u_t^T Sigma^-1 eps_t (Williams).
    control_cost: float = 0.1
    noise_sigma: Tuple[float, float] = (0.5, 0.25)  # throttle, steer (lab: 0.5 / 0.25)
    # Time correlation of the noise: eps_t = a * eps_{t-1} + sqrt(1 - a^2) * sigma * n_t.
    noise_alpha: float = 0.5
    throttle_limits: Tuple[float, float] = (0.0, 1.0)
    steer_limits: Tuple[float, float] = (-1.0, 1.0)
    # Largest change of each action per step (dt); also bounds the first step vs the last
    # command sent.
    max_rate: Tuple[float, float] = (0.25, 0.3)
    # Constant-action samples next to the noisy ones (throttle primitive_throttle with each
    # steer of primitive_steers): a sustained full turn, which time-correlated noise around
    # a slow nominal almost never draws, is always a candidate (with WaypointCost's
    # turning_radius it is how MPPI turns back for a missed goal). On by default since the
    # figure-8 measurements (docs/results/figure8.md): as good or better in every row.
    primitives: bool = True
    primitive_throttle: float = 0.4
    primitive_steers: Tuple[float, ...] = (-1.0, -0.5, 0.5, 1.0)
    # Two-segment primitives beside them (same throttle): steer a for the first fraction f
    # of the horizon, then b, for every ordered pair of distinct steers of switch_steers and
    # every f of switch_fractions (() = none; at horizon 50, 10 and 20 steps). They are the
    # shapes of WaypointCost's turning-radius cost-to-go (a turn then straight, straight then
    # a turn, one turn then the other): from a circle round a goal that lies inside the
    # full-lock circle, the way in is a short move out and a turn back, which neither the
    # constant primitives nor noise round the nominal draw.
    switch_steers: Tuple[float, ...] = (-1.0, 0.0, 1.0)
    switch_fractions: Tuple[float, ...] = (0.2, 0.4)
    # A bounded number of fresh re-solves when the chosen plan fails validation.
    retry_limit: int = 1
    seed: int = 0
    # NN_OPT (paper V-C): encode the shared state and observations once for all K samples.
    # False = NN: encode K repeated copies (the unoptimised baseline of Table 2).
    shared_encoding: bool = True
    # KBM model files: run each iteration as the fused step (control/fused.py), compiled
    # by AOTInductor in the background at start-up (or loaded from its disk cache); eager
    # meanwhile and as the fallback when compilation fails. Other models: the eager step.
    fused: bool = False

    def __post_init__(self) -> None:
        if self.num_samples < 2 or self.horizon < 1 or self.iterations < 1:
            raise ValueError('num_samples >= 2, horizon >= 1 and iterations >= 1 are required')
        if self.num_samples > MAX_SAMPLES:  # beyond it every step only fails to allocate
            raise ValueError(f'num_samples must be at most {MAX_SAMPLES}, got '
                             f'{self.num_samples}')
        if self.retry_limit < 0 or not self.control_cost >= 0:
            raise ValueError(f'retry_limit and control_cost must be >= 0, got '
                             f'{self.retry_limit}, {self.control_cost}')
        if any(not 0 < f < 1 for f in self.switch_fractions):
            raise ValueError(f'switch_fractions must be within (0, 1), got '
                             f'{list(self.switch_fractions)}')
        if self.primitives and self.num_samples < 2 + len(primitive_table(self)):
            raise ValueError('num_samples must leave room for the primitive samples')
        if self.temperature <= 0:
            raise ValueError('temperature must be positive')
        if not 0 <= self.noise_alpha < 1:
            raise ValueError('noise_alpha must be in [0, 1)')
        if min(self.noise_sigma) <= 0 or min(self.max_rate) <= 0:
            raise ValueError('noise_sigma and max_rate must be positive')
        (t0, t1), (s0, s1) = self.throttle_limits, self.steer_limits
        if not (0.0 <= t0 < t1 <= 1.0 and -1.0 <= s0 < s1 <= 1.0):  # what /cmd can carry
            raise ValueError(f'throttle_limits must be low < high within [0, 1] and '
                             f'steer_limits within [-1, 1], got {list(self.throttle_limits)}, '
                             f'{list(self.steer_limits)}')


def primitive_table(cfg: MPPIConfig) -> List[List[float]]:
    """Return the steer of each primitive sample at each step: P rows of ``horizon`` values.

    The constant ones (``primitive_steers``), then the two-segment ones (``switch_fractions``
    x the ordered pairs of distinct ``switch_steers``), switching after round(f T) steps
    (within 1 .. T - 1); none unless ``primitives``.
    """
    if not cfg.primitives:
        return []
    t = cfg.horizon
    rows = [[float(a)] * t for a in cfg.primitive_steers]
    for f in cfg.switch_fractions:
        n = min(max(int(round(f * t)), 1), t - 1) if t > 1 else 1
        rows += [[float(a)] * n + [float(b)] * (t - n)
                 for a in cfg.switch_steers for b in cfg.switch_steers if a != b]
    return rows


@dataclasses.dataclass(frozen=True)
class WaypointCost:
    """Multi-waypoint cost-to-go (paper IV, Control): progress through the next waypoints."""

    weight: float = 1.0
    power: float = 1.0
    lookahead: int = 4  # waypoints considered along the horizon
    running_weight: float = 0.1  # per-step distance to the pursued waypoint, mean over T
    # > 0: the cost-to-go from the final pose is the length of the shortest forward path of
    # this turning radius (m) to the pursued waypoint (a Dubins path to a point) instead of
    # the straight distance, so that a goal beside or behind the vehicle is far: with the
    # straight distance, stopping next to a missed goal is a local minimum. 0 = straight.
    # Default 4 m: the simulated Viking's kinematic minimum is 2.1 m / tan(0.52) = 3.7 m.
    turning_radius: float = 4.0
    # A plan reaches a waypoint within this fraction of its goal radius (the mission, which
    # says when the vehicle reached it, keeps the whole radius). With 1 the cheapest plans
    # graze the circle's edge, and at 5-6 m/s the model's error over the last second puts the
    # vehicle just outside (a recorded 1 m figure-8 run with PIAug: plans 0.64-0.85 m from
    # the goal, the vehicle 1.06 m). A margin (0.5) did not measure better over the 1 m and
    # 4 m figure-8 (docs/results/figure8.md, 2026-12-23): PIAug 1/3 at 1 m with it (one run
    # orbits the smaller target), 1/3 and 2/3 without. Default 1 (no margin). In (0, 1].
    reach_fraction: float = 1.0

    def __post_init__(self) -> None:
        if not 0 < self.reach_fraction <= 1:
            raise ValueError(f'waypoints.reach_fraction must be in (0, 1], got '
                             f'{self.reach_fraction}')
        if self.lookahead < 1:
            raise ValueError(f'waypoints.lookahead must be >= 1, got {self.lookahead}')
        if not self.turning_radius >= 0:
            raise ValueError(f'waypoints.turning_radius must be >= 0 (0 = straight), got '
                             f'{self.turning_radius}')
        _check_critic('waypoints', self, ('weight', 'running_weight'))


@dataclasses.dataclass(frozen=True)
class CostmapCost:
    """Footprint of every predicted pose looked up in the latest costmap."""

    weight: float = 1.0
    power: float = 1.0
    lethal_threshold: int = 100  # cells at or above are lethal (a constraint)
    lethal_penalty: float = 1.0e4
    unknown_cost: float = 0.0  # per footprint point and step in unobserved cells
    # Footprint: circles of this radius centred on the body axis at these x (m forward of the
    # rear axle), Nav2-style; together they cover the Viking's ~3.2 x 1.6 m body.
    footprint_x: Tuple[float, ...] = (-0.4, 1.05, 2.5)
    footprint_radius: float = 0.9

    def __post_init__(self) -> None:
        if not self.footprint_radius >= 0 or not self.footprint_x:  # 0: point footprint
            raise ValueError(f'costmap.footprint_radius must be >= 0 and footprint_x not '
                             f'empty, got {self.footprint_radius}, {list(self.footprint_x)}')
        if not 1 <= self.lethal_threshold <= 100:
            raise ValueError(f'costmap.lethal_threshold must be in [1, 100], got '
                             f'{self.lethal_threshold}')
        _check_critic('costmap', self, ('weight', 'lethal_penalty'))


@dataclasses.dataclass(frozen=True)
class SpeedCost:
    """Keep the predicted forward speed near a target and below a hard limit."""

    weight: float = 1.0
    power: float = 1.0
    target: float = 5.0
    target_weight: float = 0.01
    limit: float = 5.0
    limit_weight: float = 10.0

    def __post_init__(self) -> None:
        _check_critic('speed', self, ('weight', 'target', 'target_weight', 'limit',
                                      'limit_weight'))


@dataclasses.dataclass(frozen=True)
class SmoothnessCost:
    """Penalise changes of the action between steps (and vs the last command sent)."""

    weight: float = 1.0
    power: float = 1.0
    throttle: float = 0.5
    steer: float = 0.5

    def __post_init__(self) -> None:
        _check_critic('smoothness', self, ('weight', 'throttle', 'steer'))


@dataclasses.dataclass(frozen=True)
class CostConfig:
    """Critics chosen and weighted by name (Nav2 style)."""

    critics: Tuple[str, ...] = ('waypoints', 'costmap', 'speed', 'smoothness')
    waypoints: WaypointCost = WaypointCost()
    costmap: CostmapCost = CostmapCost()
    speed: SpeedCost = SpeedCost()
    smoothness: SmoothnessCost = SmoothnessCost()

    def __post_init__(self) -> None:
        known = [f.name for f in dataclasses.fields(self) if f.name != 'critics']
        unknown = [n for n in self.critics if n not in known]
        if unknown:  # each critic has its section here (and its function in critics.CRITICS)
            raise ValueError(f'unknown critic(s) {unknown}; known: {sorted(known)}')


@dataclasses.dataclass(frozen=True)
class ValidationConfig:
    """Checks on the chosen plan before it is used."""

    # Steps of the plan that must not touch lethal cells (the near future we trust; at most
    # the horizon is checked).
    lethal_check_steps: int = 20

    def __post_init__(self) -> None:
        if self.lethal_check_steps < 0:
            raise ValueError(f'validation.lethal_check_steps must be >= 0, got '
                             f'{self.lethal_check_steps}')


@dataclasses.dataclass(frozen=True)
class StallConfig:
    """Stall watchdog: standing still with goals left is reported and got out of.

    The vehicle is stalled when, with goals left and the controller driving (status OK),
    its speed stays below ``speed`` for more than ``time`` s. The throttle it was sent over
    that time did not move it, although the model predicted the plans would (a model that
    thinks a small throttle moves the vehicle plans to creep and stands still, e.g. on the
    CVT dead band): the throttle's lower bound is then raised to ``throttle_step`` above the
    largest of those throttles (and again by ``throttle_step`` at every further ``time`` s
    of standing still) and held until a waypoint is reached or ``hold`` s have passed since
    the last stall. Each stall is reported (status reason ``stalled: ...``).
    """

    enabled: bool = True
    speed: float = 0.2  # m/s
    time: float = 3.0  # s
    throttle_step: float = 0.1
    hold: float = 10.0  # s

    def __post_init__(self) -> None:
        if self.speed <= 0 or self.time <= 0 or self.throttle_step <= 0 or self.hold <= 0:
            raise ValueError('stall speed, time, throttle_step and hold must be positive')


@dataclasses.dataclass(frozen=True)
class MissConfig:
    """Missed-goal watchdog: a goal passed outside its circle is reported (or slowed for).

    The pursued goal is missed when the vehicle's distance to it had a minimum outside its
    radius but within ``near`` m and has since grown by more than ``margin`` m: the
    vehicle went by, or circles it (the failed 1 m figure-8 runs of PIAug orbit a goal at
    4-5 m/s: the plans entered the circle, the vehicle, turning wider than predicted, did
    not). Each miss is reported (status OK, reason ``missed goal: ...``). With ``factor`` <
    1 each miss also multiplies the speed critic's limit (and its target, kept at or below
    it) by ``factor``, down to ``min_speed`` m/s, until that goal is reached (a slower
    approach turns tighter). Off by default (``factor`` 1): in its closed-loop trial
    (factor 0.6, floor 3 m/s, docs/results/figure8.md) the shipped PIAug reached 1 of 3 on
    the 1 m figure-8's seeds 9-11 with it as without it; slowed, it crept at the CVT's
    engagement instead (with a 1.5 m/s floor, until the stall watchdog lifted its throttle).
    """

    enabled: bool = True
    near: float = 5.0  # m
    margin: float = 1.0  # m
    factor: float = 1.0  # 1 = report only
    min_speed: float = 3.0  # m/s: the top of the low-speed training domain (paper V-A)

    def __post_init__(self) -> None:
        if not (self.near > 0 and self.margin > 0 and self.min_speed > 0
                and 0 < self.factor <= 1):
            raise ValueError('miss near, margin and min_speed must be positive and factor in '
                             f'(0, 1], got {self.near}, {self.margin}, {self.min_speed}, '
                             f'{self.factor}')


@dataclasses.dataclass(frozen=True)
class TopicsConfig:
    """Topic names of mppi_node (relative; TartanDrive names by default; ``-r`` remaps too)."""

    odometry: str = 'odometry/filtered_odom'
    steering: str = 'ros_talon/current_position'
    image: str = 'multisense/left/image_rect_color'
    maps: str = 'local_maps'
    costmap: str = 'local_costmap'
    waypoints: str = 'waypoints'
    intervention: str = 'mux/intervention'
    cmd: str = 'cmd'
    status: str = 'mppi/status'
    plan: str = 'mppi/plan'
