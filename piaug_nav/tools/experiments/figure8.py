"""The closed-loop figure-8 experiment (paper V-D, Table III) through the real node graph.

One run: sim_node (lockstep), costmap_node, map_node and mppi_node as supervised processes,
the figure-8 course (``figure8_course``: 10 m waypoint spacing) as mppi_node's waypoint file,
until the controller reports DONE (plus ``done_hold`` s of deceleration in the simulator) or
the simulated time limit; the wall time of a run is bounded too. The result comes from the
simulator's ground truth (``metrics.run_metrics``). The experiment's parameters are the
``figure8`` section of ``params/figure8.yaml``; its other sections override the nodes'.
"""

import dataclasses
import json
import math
import pathlib
import time
from typing import Callable, Dict, List, NamedTuple, Optional, Sequence, Union

import numpy as np

from piaug_nav.core import paths, recording
from piaug_nav.core.control.config import MAX_SAMPLES
from piaug_nav.core.errors import UserError
from piaug_nav.core.fileio import file_digest, write_text_atomic
from piaug_nav.core.graph import GRAPHS
from piaug_nav.core.records import load_records, VALUE_FIELDS
from piaug_nav.core.waypoints import save_waypoints, Waypoints
from piaug_nav.tools.experiments import metrics as mt, stack
from piaug_nav.tools.experiments.plot import plot_runs
from piaug_nav.tools.supervisor import ProcessDied, Supervisor

# started before sim_node; mppi_node reads the course from a file (no waypoint_publisher)
NODES = tuple(n for n in GRAPHS['sim'] if n not in ('sim_node', 'waypoint_publisher'))
MONITORED = {'/mppi/status': 'piaug_msgs/msg/MPPIStatus',
             '/cmd': 'geometry_msgs/msg/TwistStamped',
             '/local_costmap': 'nav_msgs/msg/OccupancyGrid',
             '/local_maps': 'piaug_msgs/msg/LocalMaps'}
Progress = Callable[[str], None]
RESULT_FILE = 'result.json'  # in a run's directory once it finished (wall time, error, info)
# one params file or several (later ones override), as extra --params-file of every node
ParamsFiles = Union[None, str, pathlib.Path, Sequence[pathlib.Path]]


@dataclasses.dataclass(frozen=True)
class Figure8Config:
    """The experiment (params/figure8.yaml, section ``figure8``)."""

    goal_radius: float = 4.0  # m (paper: 4 and 1)
    max_speed: float = 5.0  # m/s: the speed critic's target and limit (paper: up to 5)
    runs: int = 3
    seed: int = 0  # run k uses simulator seed seed + k and MPPI seed k
    lobe_radius: float = 10.0  # m
    spacing: float = 10.0  # m between waypoints (paper: 10)
    waypoints: int = 0  # use the first N waypoints only (0 = the whole course)
    time_limit: float = 60.0  # s (sim) per run
    wall_limit: float = 1200.0  # s (wall) per run
    startup_timeout: float = 180.0  # s (wall) for the nodes to come up
    corridor: float = 5.0  # m from the course line that still counts as on the course
    mode: str = 'lockstep'  # sim_node mode
    num_samples: int = 0  # MPPI samples for this experiment; 0 = mppi_node's params (2048)
    record: bool = False  # an MCAP bag per run in <run dir>/recording (piaug_nav.core.recording)

    def __post_init__(self) -> None:
        numbers = (self.goal_radius, self.max_speed, self.lobe_radius, self.spacing,
                   self.time_limit, self.wall_limit, self.startup_timeout, self.corridor)
        if not all(math.isfinite(v) for v in numbers):  # NaN passes every comparison below
            raise ValueError(f'figure8 lengths, speeds and times must be finite, got '
                             f'{[float(v) for v in numbers]}')
        if self.goal_radius <= 0 or self.max_speed <= 0 or not 1 <= self.runs <= 1000:
            raise ValueError('goal_radius and max_speed must be positive, runs 1 to 1000')
        if self.waypoints == 1 or self.waypoints < 0:
            raise ValueError('waypoints must be 0 (all) or at least 2')
        if min(self.time_limit, self.wall_limit, self.startup_timeout) <= 0:
            raise ValueError('time limits must be positive')
        if self.num_samples < 0 or self.num_samples == 1 or self.num_samples > MAX_SAMPLES:
            raise ValueError(f'num_samples must be 0 (node default) or 2 to {MAX_SAMPLES}, '
                             f'got {self.num_samples}')
        if not 0 <= self.seed < 2 ** 63 - self.runs:  # seed + k: a ROS integer (int64)
            raise ValueError(f'seed must be from 0 to 2^63 - 1 - runs, got {self.seed}')


class RunResult(NamedTuple):
    """One run: which model and radius, its metrics, its true path and where its files are."""

    model: str
    goal_radius: float
    index: int
    metrics: mt.RunMetrics
    xy: np.ndarray  # (N, 2) true path
    run_dir: pathlib.Path
    wall_seconds: float
    info: dict  # sim_node's summary (gates, steps, why it finished)
    error: str  # a process that died or a run that hit the wall limit ('' = none)


def course(cfg: Figure8Config) -> Waypoints:
    """Return the course's waypoints (the first ``cfg.waypoints`` when shortened)."""
    from piaug_nav.core.sim.course import figure8_course
    wps = figure8_course(cfg.lobe_radius, cfg.spacing, goal_radius=cfg.goal_radius)
    if cfg.waypoints:
        n = min(cfg.waypoints, len(wps))
        wps = Waypoints(wps.positions[:n], wps.yaw[:n], wps.radius[:n], wps.frame_id)
    return wps


def course_line(cfg: Figure8Config) -> np.ndarray:
    """Return the dense closed course line (M, 2): both circles of the figure-8."""
    from piaug_nav.core.sim.course import figure8_path
    return figure8_path(cfg.lobe_radius, cfg.max_speed, 1).points[:-1]


def _progress_line(graph, label: str, wall0: float, sim0: List[float]) -> str:
    status = graph.read().get('last', {}).get('/mppi/status')
    if not status:
        return '' if sim0 else f'{label}: starting the nodes ({time.monotonic() - wall0:.0f} s)'
    if not sim0:  # status stamps are control ticks in simulated time, from start_time
        from piaug_nav.core.sim.metadata import load_sim_config
        sim0.append(load_sim_config(paths.params_file('sim.yaml')).start_time)
    sim_s = status[2] - sim0[0]
    wall_s = time.monotonic() - wall0
    names = ('OK', 'STALE_INPUT', 'NO_PLAN', 'STOPPED', 'DONE')
    code = int(status[3])
    return (f'{label}: {sim_s:5.1f} s simulated, pursuing waypoint {int(status[5])}, '
            f'{names[code] if code < len(names) else code}, {wall_s:.0f} s wall')


def run_once(model_path: str, cfg: Figure8Config, run_dir: pathlib.Path, index: int,
             params_file: ParamsFiles = None, progress: Progress = print,
             label: str = '') -> RunResult:
    """Run the figure-8 once through the node graph; return its result.

    A run that fails is a result, not an exception: a process that died or the wall limit
    becomes ``error`` (and the run a failure).
    """
    run_dir = pathlib.Path(run_dir).resolve()  # children run in the share dir
    run_dir.mkdir(parents=True, exist_ok=True)
    wps = course(cfg)
    save_waypoints(run_dir / 'waypoints.yaml', wps)
    truth_file = run_dir / 'truth.npz'
    truth_file.unlink(missing_ok=True)
    files = [params_file] if isinstance(params_file, (str, pathlib.Path)) else params_file
    # the simulator's odometry conventions first (params/simulator.yaml); later files override
    extra = [paths.params_file('simulator.yaml')] + [paths.resolve(str(p)) for p in files or []]
    start = [float(wps.positions[0, 0]), float(wps.positions[0, 1]), float(wps.yaw[0])]
    pose6 = start[:2] + [0.0, 0.0, 0.0, start[2]]  # x y z roll pitch yaw at the first sweep
    node_params = {
        'costmap_node': {'use_sim_time': True, 'initial_pose': pose6},
        'map_node': {'use_sim_time': True, 'initial_pose': pose6},
        'mppi_node': {'use_sim_time': True, 'model_path': paths.absolute(model_path),
                      'waypoint_file': str(run_dir / 'waypoints.yaml'),
                      'goal_radius': cfg.goal_radius, 'mppi.seed': index,
                      'costs.speed.target': cfg.max_speed, 'costs.speed.limit': cfg.max_speed,
                      **({'mppi.num_samples': cfg.num_samples} if cfg.num_samples else {})},
        'sim_node': {'seed': cfg.seed + index, 'mode': cfg.mode, 'start_pose': start,
                     'duration': cfg.time_limit, 'stop_when_done': True,
                     'truth_file': str(truth_file)},
    }
    wall0, error, label = time.monotonic(), '', label or f'run {index + 1}'
    with Supervisor(run_dir / 'logs') as sup:
        try:
            graph = stack.start_monitor(sup, run_dir, MONITORED)
            for name in NODES:
                stack.start_node(sup, name, extra, node_params[name])
            if cfg.record:
                stack.start_recorder(sup, run_dir / recording.BAG_NAME,
                                     recording.FIGURE8_TOPICS)
            if not stack.wait_for_graph(sup, graph, ('monitor_node',) + NODES
                                        + (('recorder_node',) if cfg.record else ()),
                                        cfg.startup_timeout):
                raise ProcessDied('graph', -1, f'nodes not up in {cfg.startup_timeout:g} s')
            stack.start_node(sup, 'sim_node', extra, node_params['sim_node'])
            last, sim0 = [0.0], []

            def report() -> None:
                if time.monotonic() - last[0] >= 10.0:
                    last[0] = time.monotonic()
                    line = _progress_line(graph, label, wall0, sim0)
                    if line:
                        progress(line)
            code = sup.wait_exit('sim_node', cfg.wall_limit, progress=report)
            if code is None:
                error = f'wall limit {cfg.wall_limit:g} s reached'
            elif code != 0:
                error = f'sim_node exited with code {code}'
        except ProcessDied as exc:
            error = f'{exc.name} died (exit {exc.returncode})'
            progress(f'{label}: {error}; last output:\n{exc.tail[-1500:]}')
    result = _result(model_path, cfg, run_dir, index, wps, truth_file,
                     time.monotonic() - wall0, error)
    if result.info:
        result.info['cpu_seconds'] = process_cpu(sup, result.info.get('cpu_seconds', 0))
    return result


def process_cpu(sup: Supervisor, sim_cpu: float) -> Dict[str, float]:
    """Return each process's CPU seconds in a finished run (user + system).

    sim_node's is its own count (``sim_cpu``, from its summary: it exits by itself, before the
    supervisor could read it), the others' as the supervisor stopped them (NaN for one that
    was gone by then).
    """
    return {'sim_node': round(sim_cpu, 1),
            **{n: round(c.last_cpu, 1) for n, c in sup.children.items() if n != 'sim_node'}}


def _result(model_path, cfg, run_dir, index, wps, truth_file, wall, error,
            info=None) -> RunResult:
    name = pathlib.Path(model_path).stem
    if not truth_file.is_file():
        empty = {k: np.zeros(0) for k in ('t', 'x', 'y', 'vx', 'collision')}
        m = mt.run_metrics(empty, wps.positions, wps.radius, course_line(cfg), cfg.time_limit)
        return RunResult(name, cfg.goal_radius, index, m._replace(reason=error or 'no truth'),
                         np.zeros((0, 2)), run_dir, wall, {}, error or 'no ground truth')
    with np.load(truth_file) as data:
        truth = {k: data[k] for k in data.files if k != 'info'}
        info = info if info is not None else json.loads(str(data['info']))
    m = mt.run_metrics(truth, wps.positions, wps.radius, course_line(cfg), cfg.time_limit)
    if error:
        m = m._replace(success=False, reason='; '.join(filter(None, [m.reason, error])))
    xy = np.column_stack([truth['x'], truth['y']])
    return RunResult(name, cfg.goal_radius, index, m, xy, run_dir, wall, info, error)


def plot_path(out_dir: pathlib.Path, model: str, radius: float) -> pathlib.Path:
    """Return where the trajectory plot of (model, goal radius) goes."""
    return out_dir / f'figure8_{model}_r{radius:g}.png'


def status_counts(run_dir: pathlib.Path) -> dict:
    """Return how many controller steps had each status in a run (from the monitor)."""
    rec = load_records(run_dir / 'records.npz').get('/mppi/status')
    if rec is None or not len(rec):
        return {}
    names = ('OK', 'STALE_INPUT', 'NO_PLAN', 'STOPPED', 'DONE')
    codes = rec.column('status').astype(int)
    out = {names[c]: int((codes == c).sum()) for c in np.unique(codes) if c < len(names)}
    for column, key in (('stalled', 'stalls'), ('missed', 'misses')):
        if rec.values.shape[1] > VALUE_FIELDS[rec.msgtype].index(column):  # older: no column
            out[key] = int((rec.column(column) > 0).sum())
    return out


def run_settings(model_path: str, cfg: Figure8Config, params_file: ParamsFiles = None) -> dict:
    """Return what a run's result depends on: the model file, the config, the params files.

    Files by their content's digest (a re-exported model or an edited params file is another
    run), so that ``--resume`` never mixes runs of other settings into one table.
    """
    files = [] if params_file is None else (
        [params_file] if isinstance(params_file, (str, pathlib.Path)) else list(params_file))

    def digest(path) -> str:
        try:
            return file_digest(paths.resolve(path))[:16]
        except OSError:
            return 'unreadable'
    return {'model': str(model_path), 'model_digest': digest(model_path),
            'config': json.loads(json.dumps(dataclasses.asdict(cfg))),
            'params': [digest(f) for f in files]}


def finished(model_path: str, cfg: Figure8Config, run_dir: pathlib.Path, index: int,
             settings: Optional[dict] = None, progress: Progress = lambda line: None
             ) -> Optional[RunResult]:
    """Return the result of a run that finished earlier in ``run_dir`` (None: not there).

    None too, with a progress line saying why, for a result file that cannot be read (an
    interrupted write of an older version) or one saved with other ``settings``
    (``run_settings``) than these, or without settings (an older version: what it was run
    with cannot be told). Without ``settings`` given, any readable result file is taken.
    """
    done = pathlib.Path(run_dir).resolve() / RESULT_FILE
    if not done.is_file():
        return None
    try:
        saved = json.loads(done.read_text())
        wall, error, info = saved['wall_seconds'], saved['error'], saved.get('info')
    except (OSError, ValueError, KeyError, TypeError) as exc:
        progress(f'{done}: unreadable ({type(exc).__name__}), the run is done again')
        return None
    if settings is not None and not isinstance(saved.get('settings'), dict):
        progress(f'{done}: saved without its settings (an older version), the run is done '
                 f'again')
        return None
    if settings is not None and saved['settings'] != settings:
        changed = sorted(k for k in settings if saved['settings'].get(k) != settings[k])
        progress(f'{done}: made with other settings ({", ".join(changed)}), the run is done '
                 f'again')
        return None
    return _result(model_path, cfg, done.parent, index, course(cfg), done.parent / 'truth.npz',
                   wall, error, info)


def run_experiment(models: Sequence[str], radii: Sequence[float], cfg: Figure8Config,
                   out_dir: pathlib.Path, params_file: ParamsFiles = None,
                   progress: Progress = print, resume: bool = False) -> List[RunResult]:
    """Run every (model, radius) ``cfg.runs`` times; plot each pair; return all results.

    Each finished run leaves ``RESULT_FILE`` in its directory; with ``resume`` such a run is
    read back instead of run again (an interrupted experiment goes on where it stopped).
    """
    results = []
    from piaug_nav.core.dynamics.modelfile import load_model
    for model in models:  # a bad file is one line and exit 2 here, not a failed run
        if not paths.resolve(model).is_file():
            raise UserError(f'model file {model} {paths.not_a_file(paths.resolve(model))}')
        load_model(paths.resolve(model))
    for model in models:
        name = pathlib.Path(model).stem
        for radius in radii:
            c = dataclasses.replace(cfg, goal_radius=float(radius))
            group = []
            for k in range(c.runs):
                label = f'{name} r={radius:g} m run {k + 1}/{c.runs}'
                run_dir = out_dir / f'{name}_r{radius:g}' / f'run{k + 1}'
                settings = run_settings(model, c, params_file)
                r = finished(model, c, run_dir, k, settings, progress) if resume else None
                if r is None:
                    progress(f'{label}: starting')
                    r = run_once(model, c, run_dir, k, params_file, progress, label)
                    write_text_atomic(r.run_dir / RESULT_FILE, json.dumps(
                        {'wall_seconds': r.wall_seconds, 'error': r.error, 'info': r.info,
                         'settings': settings}, default=str))
                else:
                    progress(f'{label}: finished earlier ({run_dir}), not run again')
                progress(f'{label}: {"success" if r.metrics.success else "FAIL"} '
                         f'({r.metrics.reason or "all goals in order"}), mean speed '
                         f'{r.metrics.mean_speed:.2f} m/s, {r.wall_seconds:.0f} s wall')
                group.append(r)
            wps = course(c)
            plot = plot_runs(plot_path(out_dir, name, radius),
                             f'figure-8, {name}, goal radius {radius:g} m (SIMULATED)',
                             course_line(c), wps.positions, wps.radius,
                             [r.xy for r in group],
                             [f'run {r.index + 1}: {"ok" if r.metrics.success else "fail"}'
                              for r in group])
            progress(f'plot: {plot}')
            results += group
    return results


def run_errors(results: Sequence[RunResult]) -> str:
    """Return one line naming the runs that did not complete ('' when every run did).

    A run that did not complete (a node process died, the wall limit) is no measurement of the
    controller: the commands that run the experiment exit 1 on it, after writing the report.
    """
    bad = [r for r in results if r.error]
    if not bad:
        return ''
    first = bad[0]
    return (f'{len(bad)} of {len(results)} runs did not complete, so their rows measure no '
            f'controller: {first.model} r={first.goal_radius:g} m run {first.index + 1}: '
            f'{first.error} (node logs in {first.run_dir})'
            + (f', and {len(bad) - 1} more' if len(bad) > 1 else ''))


def summarise(results: Sequence[RunResult]) -> List[dict]:
    """Return one Table III-like row per (model, goal radius)."""
    rows = []
    keys = list(dict.fromkeys((r.model, r.goal_radius) for r in results))
    for model, radius in keys:
        group = [r for r in results if (r.model, r.goal_radius) == (model, radius)]
        ok = [r for r in group if r.metrics.success]
        speeds = [r.metrics.mean_speed for r in ok if math.isfinite(r.metrics.mean_speed)]
        rows.append({
            'model': model, 'goal_radius': radius, 'successes': len(ok), 'runs': len(group),
            'mean_speed': float(np.mean(speeds)) if speeds else math.nan,
            'mean_speed_std': float(np.std(speeds)) if speeds else math.nan,
            'lap_time': _mean([r.metrics.lap_time for r in ok]),
            'max_speed': _mean([r.metrics.max_speed for r in group]),
            'max_deviation': float(max(r.metrics.max_deviation for r in group)),
            'stalls': sum(status_counts(r.run_dir).get('stalls', 0) for r in group),
            'misses': sum(status_counts(r.run_dir).get('misses', 0) for r in group),
            'stand_stills': sum(r.metrics.stand_stills for r in group),
            'ended_still': sum(bool(r.metrics.ends_still) for r in group),
            'wall_per_run': _mean([r.wall_seconds for r in group])})
    return rows


def _mean(values) -> float:
    values = [v for v in values if math.isfinite(v)]
    return float(np.mean(values)) if values else math.nan
