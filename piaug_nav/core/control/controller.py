"""The controller behind mppi_node, without ROS: inputs in, a safe command out.

It owns the watchdogs and the mission, asks MPPI for a plan only when every required input is
fresh, and turns every failure into throttle 0 with a status saying why (DESIGN.md
reliability rules). ``Status`` values equal piaug_msgs/MPPIStatus's constants. A stall
(``cc.StallConfig``) is reported as status OK with a reason starting ``STALL_REASON``, a
missed goal (``cc.MissConfig``) as status OK with a reason starting ``MISS_REASON``.
"""

import dataclasses
import enum
import math
import re
from typing import Callable, Optional

import torch
from torch import Tensor

from piaug_nav.core.control import config as cc, MISS_REASON, STALL_REASON
from piaug_nav.core.control.critics import CostGrid, Scene
from piaug_nav.core.control.fused import make_mppi
from piaug_nav.core.control.mission import Mission, MissWatch
from piaug_nav.core.control.mppi import Observation, Plan, Validation
from piaug_nav.core.data.conventions import ConventionsConfig
from piaug_nav.core.dynamics.contract import IMAGE_SHAPE, MAPS_SHAPE
from piaug_nav.core.errors import one_line, UserError
from piaug_nav.core.validation import InputLimits


# s: an age within this of a timeout is at it, not over it; float seconds since the epoch
# (~1.8e9) round to ~0.2 us, so two equal-in-nanoseconds ages can differ by that much
STAMP_TOLERANCE = 1e-6


def over_limit(age: float, limit: float) -> bool:
    """Whether an input ``age`` (s) is over its timeout ``limit``, by more than the rounding.

    An age equal to the limit in nanoseconds is not over it (``STAMP_TOLERANCE``); a negative
    age (a clock that jumped back, e.g. a restarted simulation) counts by its size.
    """
    return abs(age) > limit + STAMP_TOLERANCE


class Status(enum.IntEnum):
    """Controller status (the constants of piaug_msgs/MPPIStatus)."""

    OK = 0
    STALE_INPUT = 1
    NO_PLAN = 2
    STOPPED = 3
    DONE = 4


DEVICE = re.compile(r'auto|cpu|cuda(:[0-9]+)?')  # what ControllerConfig.device may name


def pick_device(name: str) -> str:
    """Return the torch device of ``device`` (auto: cuda when available, else cpu).

    Raise UserError in one line for a CUDA device this machine does not have.
    """
    if name == 'auto':
        return 'cuda' if torch.cuda.is_available() else 'cpu'
    if name.startswith('cuda'):
        if not torch.cuda.is_available():
            raise UserError(f'device {name}: CUDA is not available on this machine (torch '
                            f'{torch.__version__}); set device to auto or cpu')
        index = int(name.partition(':')[2] or 0)
        if index >= torch.cuda.device_count():
            raise UserError(f'device {name}: this machine has {torch.cuda.device_count()} '
                            'CUDA device(s)')
    return name


MAX_TIMEOUT = 60.0  # s, the largest input timeout or solve budget mppi_node takes


@dataclasses.dataclass(frozen=True)
class ControllerConfig:
    """Parameters of mppi_node (ROS names: ``group.field``)."""

    # Model file of the DESIGN.md contract; swapping KBM and PIAug is swapping this file.
    model_path: str = 'models/kbm.pt'
    device: str = 'auto'  # auto = cuda when available, else cpu
    control_rate: float = 10.0  # Hz
    odom_timeout: float = 0.5  # s without odometry -> STALE_INPUT, throttle 0
    costmap_timeout: float = 1.0
    observation_timeout: float = 1.0  # image and local maps, when the model uses them
    steering_timeout: float = 1.0
    require_costmap: bool = True
    require_steering: bool = True
    # The odometry's twist frame and heading offset (vehicle frame = child frame rotated by
    # it), Talon conversion; auto = detected online: STALE_INPUT until decided.
    conventions: ConventionsConfig = ConventionsConfig()
    waypoint_file: str = ''  # '' = take waypoints from the waypoints topic
    goal_radius: float = 0.0  # > 0 overrides every waypoint's radius
    default_goal_radius: float = 4.0  # for waypoints from a Path (no radius in the message)
    publish_rollouts: int = 0  # sampled rollouts to publish on ~/rollouts (0 = none)
    topics: cc.TopicsConfig = cc.TopicsConfig()
    mppi: cc.MPPIConfig = cc.MPPIConfig()
    costs: cc.CostConfig = cc.CostConfig()
    validation: cc.ValidationConfig = cc.ValidationConfig()
    stall: cc.StallConfig = cc.StallConfig()
    miss: cc.MissConfig = cc.MissConfig()
    # What the inputs must satisfy to be used (piaug_nav.core.validation; ROS names limits.*).
    limits: InputLimits = InputLimits()
    # Seconds a solve may take on the node clock (wall time on the vehicle; under
    # use_sim_time the simulator's, which in lockstep waits for the command): a later result
    # is dropped (throttle 0, NO_PLAN), and while a solve runs longer the watchdog publishes
    # throttle 0. 0 = odom_timeout.
    solve_budget: float = 0.0

    def __post_init__(self) -> None:
        if self.control_rate <= 0 or min(self.odom_timeout, self.costmap_timeout,
                                         self.observation_timeout, self.steering_timeout) <= 0:
            raise ValueError('control_rate and every timeout must be positive')
        if max(self.odom_timeout, self.costmap_timeout, self.observation_timeout,
               self.steering_timeout, self.solve_budget) > MAX_TIMEOUT:
            raise ValueError(f'every timeout and solve_budget must be at most {MAX_TIMEOUT:g} s '
                             '(a larger one is a node that never stops for stale input)')
        if self.solve_budget < 0:
            raise ValueError('solve_budget must be >= 0 (0 = odom_timeout)')
        if not self.goal_radius >= 0 or not self.default_goal_radius > 0:
            raise ValueError(f"goal_radius must be >= 0 (0 = the waypoints' own) and "
                             f'default_goal_radius > 0, got {self.goal_radius}, '
                             f'{self.default_goal_radius}')
        if self.publish_rollouts < 0:
            raise ValueError(f'publish_rollouts must be >= 0, got {self.publish_rollouts}')
        if not DEVICE.fullmatch(self.device):
            raise ValueError(f'device must be auto, cpu, cuda or cuda:N, got {self.device!r}')

    @property
    def budget(self) -> float:
        """The solve budget in seconds (``solve_budget``, or ``odom_timeout`` when 0)."""
        return self.solve_budget or self.odom_timeout


@dataclasses.dataclass
class Inputs:
    """Latest inputs with the time (s, node clock) each arrived; None = never."""

    state: Optional[Tensor] = None  # (16,) network state (delta filled from steering)
    state_time: float = -math.inf
    steering_time: float = -math.inf
    image: Optional[Tensor] = None  # (3, 128, 128)
    image_time: float = -math.inf
    maps: Optional[Tensor] = None  # (7, 64, 64)
    maps_time: float = -math.inf
    costmap: Optional[CostGrid] = None
    costmap_time: float = -math.inf
    intervention: bool = False


@dataclasses.dataclass(frozen=True)
class Decision:
    """What to do this control step: publish (throttle, steer) or nothing, and why."""

    publish: bool
    throttle: float
    steer: float
    status: Status
    reason: str = ''
    plan: Optional[Plan] = None


class Controller:
    """Watchdogs + mission + MPPI; ``step`` never raises for bad inputs and never emits NaN."""

    def __init__(self, model, cfg: ControllerConfig, device: str = 'cpu',
                 log: Optional[Callable[[str], None]] = None) -> None:
        self.cfg, self.model = cfg, model
        self.uses_observations = getattr(model, 'method', 'kbm') != 'kbm'
        # MPPI, or FusedMPPI with mppi.fused (it logs one line saying which step runs)
        self.mppi = make_mppi(model, cfg.mppi, cfg.costs, cfg.validation, device, log)
        self.mission: Optional[Mission] = None
        self.last_steer = 0.0
        self.stalls = 0  # stalls detected since the mission started
        self._still_since: Optional[float] = None  # standing still (driving) since
        self._still_throttle = 0.0  # largest throttle sent while standing still
        self._floor_since: Optional[float] = None  # throttle floor held since (last stall)
        self._floor_index = -1  # pursued waypoint when the floor was raised
        self.miss = MissWatch(cfg.miss, cfg.costs.speed.limit)  # missed-goal watchdog

    def set_mission(self, mission: Mission) -> None:
        """Start (or restart) a mission from its first waypoint."""
        self.mission = mission
        self.mppi.reset()
        self.stalls, self._still_since, self._floor_since = 0, None, None
        self.miss = MissWatch(self.cfg.miss, self.cfg.costs.speed.limit)

    def _watch_miss(self, xy) -> str:
        """Update the missed-goal watchdog; return the reason of a new miss."""
        watch, index = self.miss, self.mission.index
        if not self.cfg.miss.enabled or not watch.update(index, self.mission.distance(xy)):
            return ''
        slower = (f'; speed limit {watch.speed_limit:.2f} m/s until it is reached'
                  if watch.speed_limit < math.inf else '')
        return (f'{MISS_REASON}: waypoint_index {index} (of {len(self.mission.positions)}) '
                f'passed {watch.closest:.2f} m from its centre (radius '
                f'{self.mission.radius[index]:.2f} m){slower} (miss {watch.goal_misses} of '
                f'it, {watch.misses} in all)')

    def _watch_stall(self, now: float, state: Tensor) -> str:
        """Update the stall watchdog before a solve; return the reason of a new stall."""
        cfg = self.cfg.stall
        if not cfg.enabled:
            return ''
        if self._floor_since is not None and (self.mission.index != self._floor_index
                                              or now - self._floor_since > cfg.hold):
            self.mppi.set_throttle_floor(0.0)  # released: a goal reached, or held long enough
            self._floor_since = None
        speed = float(torch.hypot(state[9], state[10]))  # v_body x, y
        if speed >= cfg.speed:
            self._still_since = None
            return ''
        if self._still_since is None:
            self._still_since, self._still_throttle = now, 0.0
            return ''
        if now - self._still_since <= cfg.time:
            return ''
        floor = max(self._still_throttle, self.mppi.throttle_floor) + cfg.throttle_step
        self.mppi.set_throttle_floor(floor)
        self.stalls += 1
        self._floor_since, self._floor_index = now, self.mission.index
        reason = (f'{STALL_REASON}: {speed:.2f} m/s for {now - self._still_since:.1f} s with '
                  f'{len(self.mission.positions) - self.mission.index} goal(s) left '
                  f'(largest throttle sent {self._still_throttle:.2f}); throttle floor '
                  f'{self.mppi.throttle_floor:.2f} (stall {self.stalls})')
        self._still_since, self._still_throttle = now, 0.0
        return reason

    def _missing(self, x: Inputs) -> str:
        names = [('odometry', x.state is None), ('waypoints', self.mission is None),
                 ('steering feedback', self.cfg.require_steering and x.steering_time == -math.inf),
                 ('costmap', self.cfg.require_costmap and x.costmap is None),
                 ('FPV image', self.uses_observations and x.image is None),
                 ('local maps', self.uses_observations and x.maps is None)]
        return ', '.join(name for name, missing in names if missing)

    def _stale(self, now: float, x: Inputs) -> str:
        checks = [('odometry', x.state_time, self.cfg.odom_timeout, True),
                  ('steering feedback', x.steering_time, self.cfg.steering_timeout,
                   self.cfg.require_steering),
                  ('costmap', x.costmap_time, self.cfg.costmap_timeout, self.cfg.require_costmap),
                  ('FPV image', x.image_time, self.cfg.observation_timeout,
                   self.uses_observations),
                  ('local maps', x.maps_time, self.cfg.observation_timeout,
                   self.uses_observations)]
        return ', '.join(f'{name} {now - t:.2f} s old' for name, t, limit, needed in checks
                         if needed and over_limit(now - t, limit))

    def check(self, now: float, x: Inputs) -> Optional[Decision]:
        """Return the stop (or wait) that missing or stale inputs call for, else None.

        Pure (no MPPI state is touched), so that the watchdog may call it from its own thread
        while a solve runs.
        """
        missing = self._missing(x)
        if missing:
            return Decision(False, 0.0, 0.0, Status.STALE_INPUT, f'waiting for {missing}')
        stale = self._stale(now, x)
        if stale:
            return Decision(True, 0.0, _finite(self.last_steer), Status.STALE_INPUT,
                            f'stale input: {stale}')
        return None

    def _stop(self, status: Status, reason: str, plan: Optional[Plan] = None) -> Decision:
        self.mppi.stop()
        self._still_since = None  # standing still because it was stopped is no stall
        return Decision(True, 0.0, _finite(self.last_steer), status, reason, plan)

    def step(self, now: float, x: Inputs) -> Decision:
        """Decide this control step's command at time ``now`` (s, same clock as the inputs)."""
        missing = self._missing(x)
        if missing:
            return Decision(False, 0.0, 0.0, Status.STALE_INPUT, f'waiting for {missing}')
        if x.intervention:
            self.mppi.reset()
            self._still_since = self._floor_since = None
            return Decision(False, 0.0, 0.0, Status.STOPPED, 'human intervention: output paused')
        stale = self._stale(now, x)
        if stale:
            return self._stop(Status.STALE_INPUT, f'stale input: {stale}')
        if not torch.isfinite(x.state).all():
            return self._stop(Status.STALE_INPUT, 'odometry state is not finite')
        outside = _outside(x.costmap, x.state) if self.cfg.require_costmap else ''
        if outside:  # odometry and costmap disagree on where the vehicle is: do not drive
            return self._stop(Status.STALE_INPUT, outside)
        self.mission.update(x.state[:2].numpy())
        if self.mission.done:
            return self._stop(Status.DONE, 'last waypoint reached')
        stall = self._watch_stall(now, x.state)
        missed = self._watch_miss(x.state[:2].numpy())
        return self._solve(x, ' and '.join(r for r in (stall, missed) if r))

    def _solve(self, x: Inputs, note: str = '') -> Decision:
        waypoints = self.cfg.costs.waypoints
        wps, radius = self.mission.upcoming(waypoints.lookahead)
        scene = Scene(torch.as_tensor(wps, dtype=torch.float32),  # reach_fraction of each radius
                      torch.as_tensor(radius * waypoints.reach_fraction, dtype=torch.float32),
                      x.costmap, self.miss.speed_limit)
        obs = Observation(x.state, _or_zeros(x.image, IMAGE_SHAPE), _or_zeros(x.maps, MAPS_SHAPE))
        try:
            plan = self.mppi.command(obs, scene)
        except (RuntimeError, torch.jit.Error) as exc:  # a model failing at run time: stop
            return self._stop(Status.NO_PLAN, f'solve failed: {one_line(exc)}')
        if plan.validation is not Validation.OK:
            return self._stop(Status.NO_PLAN, f'plan failed validation: '
                              f'{plan.validation.name.lower()}', plan)
        throttle, steer = (float(v) for v in plan.action)
        if not (math.isfinite(throttle) and math.isfinite(steer)):
            return self._stop(Status.NO_PLAN, 'non-finite command', plan)
        self.last_steer = steer
        if self._still_since is not None:
            self._still_throttle = max(self._still_throttle, throttle)
        warming = getattr(self.mppi, 'warming_up', False)  # OK, and says so in the status
        return Decision(True, throttle, steer, Status.OK,
                        note or ('warming up: fused step compiling, eager step meanwhile'
                                 if warming else ''), plan)


def _or_zeros(t: Optional[Tensor], shape) -> Tensor:
    return torch.zeros(shape) if t is None else t


def _outside(grid: Optional[CostGrid], state: torch.Tensor) -> str:
    """Return why the vehicle's position lies outside the costmap, or '' if it lies inside.

    The local costmap is built around the vehicle; odometry outside it (a relocation, a
    stray message, a costmap of another place) would be scored on unknown cells only.
    """
    if grid is None:
        return ''
    height, width = grid.cells.shape
    x, y = float(state[0]), float(state[1])
    x0, y0 = float(grid.origin[0]), float(grid.origin[1])
    x1, y1 = x0 + width * grid.resolution, y0 + height * grid.resolution
    if x0 <= x <= x1 and y0 <= y <= y1:
        return ''
    return (f'vehicle at ({x:.1f}, {y:.1f}) m outside the costmap [{x0:.1f}, {x1:.1f}] x '
            f'[{y0:.1f}, {y1:.1f}] m')


def _finite(value: float) -> float:
    return value if math.isfinite(value) else 0.0
