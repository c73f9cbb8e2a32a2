"""Check how well a KBM fitted to low-speed simulated data predicts the truth model (5 s).

1. Drive the ``low`` profile (training domain, <= 3 m/s) and sample the ground truth at
   dt = 0.1 s: KBM states [x, y, yaw, v, delta] (v = signed forward speed of the vehicle
   origin, delta = true wheel angle), pitch (nose up > 0) and the /cmd actions.
2. Fit the KBM's constants (all of ``dynamics.kbm.CONSTANT_NAMES``) with the dynamics
   package's identification (``dynamics.identify.fit_kbm``) on 5-s windows (with the
   measured pitch of every step).
3. Drive the ``balanced`` profile (evaluation domain) with another seed (another world),
   roll the fitted KBM out over every 5-s window (stride 1 s) from the true initial state
   with the true actions and the initial pitch held over the rollout (conventions.md: the
   KBM's pitch is an input held constant, as in the lab's KBM and in MPPI), and average the
   errors within the horizon like the paper: position (L2 of x, y), |yaw| and |v|.
4. Group windows like the paper's Table 1 by mean |v|, |pitch| and |yaw rate| and write the
   tables (Markdown) with the command that produced them.
5. Open loop (``openloop``): on inclined planes, reach a speed, then 5 s of random
   (Ornstein-Uhlenbeck) throttle and steer that do not compensate the slope, as MPPI's
   sampled action sequences do not; the same KBM predicts those windows.
Windows in which the human driver braked are left out of fitting and evaluation (the
drive-by-wire has no brake and the KBM has no brake input); their share is reported.
Simulated data only: this checks that the simulator shows the phenomena the paper is about.
"""

import argparse
import pathlib
import sys
from typing import Dict, List, Sequence

import numpy as np

from piaug_nav.tools.commands import argtypes

BANDS = {  # paper Table 1: low, med, high upper bounds of mean |v|, |pitch|, |yaw rate|
    'V': (3.0, 5.0, 7.0), 'Theta': (0.05, 0.12, 1.57), 'Psi': (0.05, 0.12, 1.57)}
LEVELS = ('low', 'med', 'high')
DT, HORIZON, STRIDE = 0.1, 50, 10


def drive(profile: str, seconds: float, seed: int) -> Dict[str, np.ndarray]:
    """Return the ground truth (every integration tick) of a drive with ``profile``."""
    from piaug_nav.core.sim.config import DriverConfig, SimConfig
    from piaug_nav.core.sim.driver import Driver
    from piaug_nav.core.sim.record import DRIVER_STREAM
    from piaug_nav.core.sim.simulator import Simulator
    from piaug_nav.core.sim.world import World
    config = SimConfig(seed=seed, driver=DriverConfig(profile=profile))
    world = World.from_config(config)
    sim = Simulator(config, world, sensors=False)
    rng = np.random.default_rng(np.random.SeedSequence([seed, DRIVER_STREAM]))
    driver = Driver(config.driver, world, config.vehicle, rng, 1.0 / config.control_rate_hz)
    for _ in range(int(round(seconds * config.control_rate_hz))):
        sim.step(*driver.act(sim.snapshot()))
    return sim.truth()


def windows(truth: Dict[str, np.ndarray], starts: np.ndarray = None) -> Dict[str, np.ndarray]:
    """Return 5-s windows at dt = 0.1 s (every second, or at the step indices ``starts``).

    :return: states (W, 51, 5), actions (W, 50, 2), pitch (W, 51) and each window's mean
        |v|, |pitch|, |yaw rate| and whether the driver braked in it
    """
    ticks = int(round(DT / (truth['t'][1] - truth['t'][0])))
    idx = np.arange(ticks - 1, len(truth['t']) - 1, ticks)  # t = 0.1, 0.2, ...
    yaw = np.unwrap(truth['yaw'][idx])
    states = np.column_stack([truth['x'][idx], truth['y'][idx], yaw, truth['vx'][idx],
                              truth['delta'][idx]])
    actions = np.column_stack([truth['throttle_cmd'][idx + 1], truth['steer_cmd'][idx + 1]])
    pitch = -truth['pitch'][idx]
    # step k runs from idx[k] to idx[k + 1]: did the human press the brake in it?
    braked = truth['brake'][ticks:ticks * len(idx)].reshape(-1, ticks).max(axis=1) > 0
    if starts is None:
        starts = np.arange(0, len(idx) - HORIZON, STRIDE)
    span = np.asarray(starts)[:, None] + np.arange(HORIZON + 1)
    return {'states': states[span], 'actions': actions[span[:, :-1]],
            'pitch': pitch[span], 'braked': braked[span[:, :-1]].any(axis=1),
            'speed': np.abs(states[span, 3]).mean(1), 'tilt': np.abs(pitch[span]).mean(1),
            'yaw_rate': np.abs(np.diff(yaw[span], axis=1)).mean(1) / DT}


def fit(train: Dict[str, np.ndarray]):
    """Fit every KBM constant on the brake-free training windows (dynamics.identify)."""
    import torch

    from piaug_nav.core.dynamics.identify import fit_kbm
    keep = ~train['braked']
    as_tensor = (lambda a: torch.as_tensor(a[keep], dtype=torch.float64))
    return fit_kbm(as_tensor(train['states']), as_tensor(train['actions']),
                   as_tensor(train['pitch']), horizon=HORIZON, stride=HORIZON)


def errors(config, data: Dict[str, np.ndarray]) -> Dict[str, np.ndarray]:
    """Return per-window mean position, yaw and speed errors of the KBM's 5-s rollouts."""
    import torch

    from piaug_nav.core.dynamics.kbm import kbm_rollout
    x0 = torch.as_tensor(data['states'][:, 0], dtype=torch.float64)
    with torch.no_grad():
        pitch = np.repeat(data['pitch'][:, :1], HORIZON, axis=1)  # held (conventions.md)
        pred = kbm_rollout(x0, torch.as_tensor(data['actions'], dtype=torch.float64),
                           torch.as_tensor(pitch, dtype=torch.float64),
                           torch.tensor(config.constants(), dtype=torch.float64), config.dt,
                           config.gravity, config.max_steer, config.min_speed,
                           config.max_speed).numpy()
    true = data['states'][:, 1:]
    position = np.hypot(*(pred[..., :2] - true[..., :2]).transpose(2, 0, 1))
    yaw = np.abs(np.angle(np.exp(1j * (pred[..., 2] - true[..., 2]))))
    return {'position': position.mean(1), 'final_position': position[:, -1],
            'yaw': yaw.mean(1), 'speed': np.abs(pred[..., 3] - true[..., 3]).mean(1)}


def level(values: np.ndarray, bands: Sequence[float]) -> np.ndarray:
    """Return the Table 1 level index (0 low, 1 med, 2 high; 3 beyond) of each value."""
    return np.searchsorted(np.asarray(bands), values, side='left')


def group_rows(data, err, fixed: str, axis: str, keep: np.ndarray) -> List[list]:
    """Rows (V level x ``axis`` level, ``fixed`` attribute low) of mean errors."""
    names = {'Theta': 'tilt', 'Psi': 'yaw_rate'}
    v = level(data['speed'], BANDS['V'])
    other = level(data[names[axis]], BANDS[axis])
    low = level(data[names[fixed]], BANDS[fixed]) == 0
    rows = []
    for i, vl in enumerate(LEVELS):
        for j, ol in enumerate(LEVELS):
            sel = low & (v == i) & (other == j) & keep
            if sel.sum() == 0:
                rows.append([f'V_{vl}', f'{axis}_{ol}', 0, '-', '-', '-', '-'])
                continue
            rows.append([f'V_{vl}', f'{axis}_{ol}', int(sel.sum()),
                         f'{err["position"][sel].mean():.2f}',
                         f'{err["final_position"][sel].mean():.2f}',
                         f'{err["yaw"][sel].mean():.3f}', f'{err["speed"][sel].mean():.2f}'])
    return rows


def openloop_rows(config, runs: List[dict]) -> List[list]:
    """Rows (slope, direction, start speed) of the KBM's errors in open-loop windows."""
    from piaug_nav.core.sim.openloop import LEAD_IN
    start = int(round(LEAD_IN / DT)) - 1  # the sample at t = LEAD_IN
    rows = []
    keys = sorted({(r['slope'], r['uphill'], r['speed']) for r in runs},
                  key=lambda k: (k[0], not k[1], k[2]))
    for slope, uphill, speed in keys:
        group = [windows(r['truth'], [start]) for r in runs
                 if (r['slope'], r['uphill'], r['speed']) == (slope, uphill, speed)]
        data = {k: np.concatenate([g[k] for g in group]) for k in group[0]}
        err = errors(config, data)
        rows.append([f'{slope:g}', 'flat' if slope == 0 else ('up' if uphill else 'down'),
                     f'{speed:g}', len(group), f'{data["speed"].mean():.2f}',
                     f'{data["tilt"].mean():.3f}', f'{err["position"].mean():.2f}',
                     f'{err["final_position"].mean():.2f}', f'{err["speed"].mean():.2f}'])
    return rows


HEAD = ['V (mean abs v)', 'group', 'windows', 'pos err m (mean over 5 s)', 'pos err m at 5 s',
        'yaw err rad', 'speed err m/s']


def _intro(args, fitted, train, data, err) -> List[str]:
    ref = (level(data['speed'], BANDS['V']) == 0) & ~data['braked']
    ref &= (level(data['tilt'], BANDS['Theta']) == 0) & (level(data['yaw_rate'],
                                                               BANDS['Psi']) == 0)
    c = fitted.config
    constants = ', '.join(f'{name} {getattr(c, name):.4g}' for name in
                          ('wheelbase', 'k_throttle', 'k_brake', 'k_friction', 'k_gravity',
                           'k_steer', 'steer_gain'))
    return [
        "# KBM vs the simulator's truth model: 5-s prediction error (SIMULATED DATA)", '',
        f'Produced by `{args.command}`', '',
        f'KBM fitted with `dynamics.identify.fit_kbm` (all constants, 5-s windows) on '
        f'{args.train_duration:g} s of the `low` profile (seed {args.seed}, mean |v| '
        f'{train["speed"].mean():.2f} m/s, {int((~train["braked"]).sum())} brake-free '
        f'windows): {constants}. Its error on those training windows: position '
        f'{fitted.rmse["x"]:.2f} / {fitted.rmse["y"]:.2f} m (x / y RMSE over all steps).', '',
        f'Evaluated on {args.eval_duration:g} s of the `balanced` profile (seed '
        f'{args.seed + 1}, another world): {len(err["position"])} windows of 5 s every 1 s, '
        f'{int(data["braked"].sum())} of them with braking. Errors are averaged over the '
        '50 steps of each window (paper Sec. V), then over the windows of a group; groups '
        "by mean |v|, |pitch|, |yaw rate| with the thresholds of the paper's Table 1. The "
        'KBM is given the true actions; its pitch input is the initial pitch, held over the '
        '5 s (conventions.md; the identification itself used the measured pitch of every '
        'step).', '',
        'Reference group (V_low, Theta_low, Psi_low, brake-free): mean position error '
        f'{err["position"][ref].mean():.2f} m.', '']


def report(args, fitted, train, data, err, runs) -> str:
    """Return the Markdown report."""
    from piaug_nav.tools.bench.common import markdown_table
    free, every = ~data['braked'], np.ones_like(data['braked'])
    lines = _intro(args, fitted, train, data, err) + [
        '## Turning on flat ground (Theta_low), brake-free windows', '',
        markdown_table(HEAD, group_rows(data, err, 'Theta', 'Psi', free)), '',
        '## Straight driving on slopes (Psi_low), brake-free windows', '',
        markdown_table(HEAD, group_rows(data, err, 'Psi', 'Theta', free)), '',
        "## Straight driving on slopes (Psi_low), all windows (the human's braking included)",
        '', markdown_table(HEAD, group_rows(data, err, 'Psi', 'Theta', every)), '',
        '## Open loop on inclined planes (random throttle and steer, sim.openloop)', '',
        'Reach the start speed on a plane (dirt), then 5 s of Ornstein-Uhlenbeck throttle '
        '(std 0.15 around the throttle that held the speed) and steer (std 0.1); the same '
        'fitted KBM predicts the 5 s.', '',
        markdown_table(['slope rad', 'direction', 'start speed m/s', 'runs', 'mean |v| m/s',
                        'mean |pitch| rad', 'pos err m (mean over 5 s)', 'pos err m at 5 s',
                        'speed err m/s'], openloop_rows(fitted.config, runs)), '']
    return '\n'.join(lines)


def main(argv: List[str] = None) -> int:
    """Run the check and write the report."""
    parser = argparse.ArgumentParser(prog='python -m piaug_nav.tools.harness.kbm_check',
                                     description=__doc__.split('\n')[0])
    parser.add_argument('--train-duration', type=argtypes.real(0.0, 1e6, low_open=True),
                        default=1200.0)
    parser.add_argument('--eval-duration', type=argtypes.real(0.0, 1e6, low_open=True),
                        default=2400.0)
    parser.add_argument('--seed', type=argtypes.seed, default=0)
    parser.add_argument('--out', type=argtypes.path,
                        default=pathlib.Path('docs/results/sim_kbm_error.md'))
    args = parser.parse_args(argv)
    args.command = ('python -m piaug_nav.tools.harness.kbm_check ' + ' '.join(
        sys.argv[1:] if argv is None else argv)).strip()
    print('driving the low profile ...', file=sys.stderr)
    train = windows(drive('low', args.train_duration, args.seed))
    print('fitting the KBM ...', file=sys.stderr)
    fitted = fit(train)
    print('driving the balanced profile ...', file=sys.stderr)
    data = windows(drive('balanced', args.eval_duration, args.seed + 1))
    err = errors(fitted.config, data)
    print('open-loop manoeuvres on planes ...', file=sys.stderr)
    from piaug_nav.core.sim.openloop import manoeuvres
    text = report(args, fitted, train, data, err, manoeuvres(seed=args.seed))
    from piaug_nav.core.fileio import write_text_atomic
    write_text_atomic(args.out, text)
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
