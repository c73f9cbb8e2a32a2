"""The fused KBM MPPI step (control/fused.py) gives the eager step's plans; its fallbacks.

Same seed, same inputs: the fused step draws the same white noise from the controller's
generator, so plans agree to float rounding. Tolerance: actions 1e-5 (absolute), costs 1e-4
(relative). The eager KBM file integrates with kbm_scan (matrix products), the fused step
step by step (kbm_rollout's order): both are paper Eq. 2b, with different rounding. The
compiled step is built by AOTInductor into packages in a cache of the test's own.
"""

import threading

from helpers.toy_model import state_at
import numpy as np
import pytest
import torch

from piaug_nav.core.control import config as cc, fused
from piaug_nav.core.control.controller import Controller, ControllerConfig, Inputs, Status
from piaug_nav.core.control.critics import CostGrid, Scene
from piaug_nav.core.control.mission import Mission
from piaug_nav.core.control.mppi import MPPI, Observation
from piaug_nav.core.dynamics.kbm import KBMConfig, KBMModelFile
from piaug_nav.core.dynamics.modelfile import export_model
from piaug_nav.core.waypoints import Waypoints

K, T = 64, 10


@pytest.fixture(scope='module')
def kbm_file(tmp_path_factory):
    path = tmp_path_factory.mktemp('kbm') / 'kbm.pt'
    return export_model(KBMModelFile(), path, dt=0.1, method='kbm', model_name='kbm',
                        metadata={})


def _scene() -> Scene:
    """Two waypoints near the start and a costmap with ordinary and lethal cells on the way."""
    g = torch.Generator().manual_seed(3)
    cells = torch.randint(0, 60, (40, 50), generator=g).float()
    cells[18:24, 20:24] = 100.0  # lethal, 2-4 m ahead
    cells[0:3, :] = -1.0  # unknown
    grid = CostGrid(cells, torch.tensor([-8.0, -10.0]), 0.4)
    return Scene(torch.tensor([[3.0, 1.0], [6.0, -2.0], [9.0, 0.0]]), torch.full((3,), 1.0),
                 grid)


def _obs(v: float = 2.0) -> Observation:
    return Observation(state_at(0.0, 0.0, 0.1, v=v), torch.zeros(3, 128, 128),
                       torch.zeros(7, 64, 64))


def _plans(mppi, steps: int = 3):
    return [mppi.command(_obs(), _scene()) for _ in range(steps)]


def _assert_same(a, b) -> None:
    for pa, pb in zip(a, b):
        torch.testing.assert_close(pa.actions, pb.actions, atol=1e-5, rtol=0)
        assert pa.min_cost == pytest.approx(pb.min_cost, rel=1e-4)
        assert pa.mean_cost == pytest.approx(pb.mean_cost, rel=1e-4)
        for name in pa.breakdown:
            assert pa.breakdown[name] == pytest.approx(pb.breakdown[name], rel=1e-4, abs=1e-5)
        assert pa.validation == pb.validation


CONFIGS = [cc.MPPIConfig(num_samples=K, horizon=T),
           cc.MPPIConfig(num_samples=K, horizon=T, primitives=True, iterations=2,
                         max_rate=(0.1, 0.2))]
COSTS = [cc.CostConfig(),
         cc.CostConfig(waypoints=cc.WaypointCost(turning_radius=5.0, power=2.0),
                       critics=('waypoints', 'costmap', 'smoothness'))]


@pytest.mark.parametrize('case', [0, 1])
def test_hand_fused_step_gives_the_eager_plan(kbm_file, case):
    cfg, costs = CONFIGS[case], COSTS[case]
    eager = _plans(MPPI(kbm_file, cfg, costs))
    plans = _plans(fused.FusedMPPI(kbm_file, cfg, costs, compiled=False))
    assert plans[0].breakdown['costmap'] > 0  # the costmap part is exercised
    _assert_same(eager, plans)


def test_a_speed_limit_of_the_scene_binds_the_fused_step_as_it_binds_the_eager_one(kbm_file):
    scene = _scene()._replace(speed_limit=1.0)  # the missed-goal watchdog's cap
    plans = [[mppi.command(_obs(), scene) for _ in range(3)]
             for mppi in (MPPI(kbm_file, CONFIGS[0], COSTS[0]),
                          fused.FusedMPPI(kbm_file, CONFIGS[0], COSTS[0], compiled=False))]
    free = MPPI(kbm_file, CONFIGS[0], COSTS[0]).command(_obs(), _scene())
    assert plans[1][0].breakdown['speed'] > 2 * free.breakdown['speed']  # 2 m/s over 1 costs
    _assert_same(*plans)


def test_the_stall_floor_binds_the_fused_step_as_it_binds_the_eager_one(kbm_file):
    # Until 2026-12-25 the fused step clamped to MPPIConfig's constant limits: with the stall
    # watchdog's floor raised, its samples fell below it, every plan failed validation
    # (OUT_OF_BOUNDS) and the controller sent throttle 0 where it was to get moving.
    cfg = cc.MPPIConfig(num_samples=K, horizon=T, primitives=True)
    plans = []
    for mppi in (MPPI(kbm_file, cfg, COSTS[0]),
                 fused.FusedMPPI(kbm_file, cfg, COSTS[0], compiled=False)):
        mppi.set_throttle_floor(0.4)  # no costmap: the floor's plan may not swerve
        plans.append([mppi.command(_obs(), _scene()._replace(costmap=None)) for _ in range(3)])
    for plan in plans[1]:
        assert plan.validation.name == 'OK'
        assert float(plan.actions[:, 0].min()) >= 0.4 - 1e-6
    _assert_same(*plans)


def test_compiled_step_gives_the_eager_plan_and_is_cached(kbm_file, monkeypatch, tmp_path):
    monkeypatch.setenv('TORCHINDUCTOR_CACHE_DIR', str(tmp_path))
    eager = _plans(MPPI(kbm_file, CONFIGS[0], COSTS[0]))
    log = []
    mppi = fused.FusedMPPI(kbm_file, CONFIGS[0], COSTS[0], log=log.append, background=False)
    assert mppi.state == 'compiled', mppi.reason
    assert len(log) == 1 and 'compiled by AOTInductor' in log[0], log
    _assert_same(eager, _plans(mppi))
    packages = sorted(tmp_path.glob('fused_kbm_*.pt2'))
    assert [p.name.split('_')[2] for p in packages] == ['body', 'finish']
    # a second start-up loads both packages; a corrupt one is removed and compiled again
    log.clear()
    again = fused.FusedMPPI(kbm_file, CONFIGS[0], COSTS[0], log=log.append, background=False)
    assert again.state == 'compiled' and len(log) == 1 and 'loaded from the cache' in log[0]
    _assert_same(eager, _plans(again))
    # a corrupt package is removed and compiled again (here the compiler fails: eager step)
    packages[1].write_bytes(b'not a package')
    log.clear()
    built = []

    def no_compiler(program, package_path):
        built.append(package_path)
        raise RuntimeError('no C++ compiler')
    monkeypatch.setattr(torch._inductor, 'aoti_compile_and_package', no_compiler)
    third = fused.FusedMPPI(kbm_file, CONFIGS[0], COSTS[0], log=log.append, background=False)
    assert 'unreadable' in log[0] and packages[1].name in log[0], log
    assert len(built) == 1 and 'finish' in built[0]  # only the corrupt part is rebuilt
    assert third.state == 'failed' and not packages[1].exists()
    _assert_same(eager, _plans(third))


def test_the_cache_names_everything_a_package_is_compiled_from():
    def digest(cfg, costs, kbm=KBMConfig()):
        step = fused.FusedKBMStep(cfg, costs, kbm, torch.device('cpu'))
        return step._digest('body', (torch.zeros(3),))
    base = digest(CONFIGS[0], COSTS[0])
    assert base == digest(CONFIGS[0], COSTS[0])
    assert len({base, digest(CONFIGS[1], COSTS[0]), digest(CONFIGS[0], COSTS[1]),
                digest(CONFIGS[0], COSTS[0], KBMConfig(wheelbase=2.4)),
                digest(cc.MPPIConfig(num_samples=K + 1, horizon=T), COSTS[0])}) == 5
    # what the compiled parts never read does not name another package (a run's seed)
    assert digest(cc.MPPIConfig(num_samples=K, horizon=T, seed=7, retry_limit=3), COSTS[0]) \
        == base


def test_failed_compilation_falls_back_to_the_eager_step(kbm_file, monkeypatch, tmp_path):
    def unavailable(*args, **kwargs):
        raise RuntimeError('no C++ compiler')
    monkeypatch.setenv('TORCHINDUCTOR_CACHE_DIR', str(tmp_path))  # nothing cached
    monkeypatch.setattr(torch._inductor, 'aoti_compile_and_package', unavailable)
    log = []
    mppi = fused.FusedMPPI(kbm_file, CONFIGS[0], COSTS[0], log=log.append, background=False)
    assert mppi.state == 'failed' and 'no C++ compiler' in mppi.reason
    assert log == ['MPPI step: eager (fused step compilation failed: RuntimeError: '
                   'no C++ compiler)']
    assert list(tmp_path.glob('fused_kbm_*')) == []  # no half-written package left
    _assert_same(_plans(MPPI(kbm_file, CONFIGS[0], COSTS[0])), _plans(mppi))


def test_network_models_and_the_switch_off_use_the_eager_step(kbm_file):
    class Net:
        method = 'piaug'
    log = []
    assert type(fused.make_mppi(kbm_file, CONFIGS[0], COSTS[0], log=log.append)) is MPPI
    mppi = fused.FusedMPPI(Net(), CONFIGS[0], COSTS[0], log=log.append)
    assert mppi.state == 'eager' and mppi.step_fn is None
    assert log == ['MPPI step: eager (mppi.fused is off)',
                   "MPPI step: eager (model method 'piaug' is not kbm)"]


def test_controller_answers_while_warming_up_and_says_so(kbm_file, monkeypatch):
    release = threading.Event()
    monkeypatch.setattr(fused.FusedMPPI, '_warm_up', lambda self: release.wait(30))
    cfg = ControllerConfig(require_costmap=False, require_steering=False,
                           mppi=cc.MPPIConfig(num_samples=K, horizon=T, fused=True))
    controller = Controller(kbm_file, cfg)
    controller.set_mission(Mission(Waypoints(np.array([[5.0, 0.0, 0.0]]), np.zeros(1),
                                             np.ones(1))))
    try:
        assert controller.mppi.warming_up
        decision = controller.step(0.0, Inputs(state=state_at(0.0, 0.0, 0.0, v=1.0),
                                               state_time=0.0))
        assert decision.status is Status.OK and decision.publish
        assert decision.reason.startswith('warming up')
    finally:
        release.set()
        controller.mppi.wait(30)


def test_cache_dir_is_the_user_cache_not_the_repository(monkeypatch, tmp_path):
    monkeypatch.delenv('TORCHINDUCTOR_CACHE_DIR', raising=False)
    monkeypatch.setenv('XDG_CACHE_HOME', str(tmp_path))
    assert fused.cache_dir() == tmp_path / 'piaug_nav' / 'inductor'
    monkeypatch.setenv('TORCHINDUCTOR_CACHE_DIR', str(tmp_path / 'x'))
    assert fused.cache_dir() == tmp_path / 'x'
