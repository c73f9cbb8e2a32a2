"""MPPI with a network file: NN_OPT equals NN; the quick benchmark writes every row."""

import json
import subprocess
import sys

from helpers.checks import assert_one_error_line
from helpers.toy_model import state_at
import pytest
import torch

from piaug_nav.core.control import config as cc
from piaug_nav.core.control.critics import Scene
from piaug_nav.core.control.mppi import MPPI, Observation
from piaug_nav.core.dynamics.modelfile import export_model
from piaug_nav.core.dynamics.network import NetworkConfig, PIAugNet


@pytest.fixture(scope='module')
def net_file(tmp_path_factory):
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp('net') / 'net.pt'
    return export_model(PIAugNet(NetworkConfig()), path, dt=0.1, method='piaug',
                        model_name='untrained', metadata={})


def test_nn_opt_command_equals_nn_command(net_file):
    g = torch.Generator().manual_seed(1)
    obs = Observation(state_at(1.0, 2.0, 0.3, v=2.0), torch.rand(3, 128, 128, generator=g),
                      torch.rand(7, 64, 64, generator=g))
    scene = Scene(torch.tensor([[10.0, 5.0], [20.0, 5.0]]), torch.full((2,), 3.0), None)
    plans = [MPPI(net_file, cc.MPPIConfig(num_samples=32, horizon=8, shared_encoding=shared),
                  cc.CostConfig()).command(obs, scene) for shared in (True, False)]
    torch.testing.assert_close(plans[0].actions, plans[1].actions, atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(plans[0].states, plans[1].states, atol=1e-4, rtol=1e-5)


def test_quick_benchmark_writes_all_cases_and_targets(tmp_path):
    out = tmp_path / 'mppi.json'
    result = subprocess.run([sys.executable, '-m', 'piaug_nav', 'bench', 'mppi', '--quick',
                             '--device', 'cpu', '--json', str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    data = json.loads(out.read_text())
    cases = {(r['case'], r['K']) for r in data['rows']}
    for k in (64, 128):
        for case in ('KBM', 'pytorch_mppi', 'PIAug NN_OPT', 'PIAug NN', 'PIAug rollout'):
            assert (case, k) in cases
    assert all(r['time_s'] > 0 and r['peak_mem_bytes'] >= 0 for r in data['rows'])
    assert {t['name'] for t in data['targets']} == {'KBM step / pytorch_mppi step',
                                                    'PIAug NN_OPT step / PIAug rollout'}
    assert '| KBM (cpu) |' in result.stdout
    # the stage breakdown of the target K (the largest here): every stage of the step
    staged = {r['case']: r['stages_ms'] for r in data['rows'] if 'stages_ms' in r}
    assert set(staged) == {'KBM', 'PIAug NN_OPT'}
    stages = {'mppi.encode', 'mppi.sample', 'mppi.rollout', 'mppi.update',
              'mppi.plan_and_validate'} | {f'mppi.critic.{n}' for n in cc.CostConfig().critics}
    assert all(set(s) == stages and min(s.values()) > 0 for s in staged.values()), staged


@pytest.mark.parametrize('argv, message', [
    (['--K', '1'], 'argument --K: must be an integer from 18'),
    # the search steps by 64: a cap below it measured nothing and said 0 (search cap)
    (['--fit-max-k', '50'], 'argument --fit-max-k: must be an integer from 64'),
])
def test_bad_arguments_exit_2(argv, message):
    result = subprocess.run([sys.executable, '-m', 'piaug_nav', 'bench', 'mppi', *argv],
                            capture_output=True, text=True, timeout=120)
    assert_one_error_line(result.returncode, result.stderr, f'piaug bench mppi: error: {message}')


@pytest.mark.parametrize('fits_up_to, max_k, want', [
    (1000, 65536, (960, False)),   # 64, 128, ..., 1024 fails; bisection 512..1024 -> 960
    (10 ** 9, 128, (128, True)),   # --quick's cap: 192 was tried and reported before
    (10 ** 9, 1000, (960, True)),  # a cap that is no multiple of 64: nothing above it tried
    (150, 200, (128, False)),      # 192 tried (<= 200) and failed: a real limit, not the cap
    (10, 65536, (0, False)),       # not even 64 fits
])
def test_largest_fitting_k_never_tries_a_k_above_the_cap(fits_up_to, max_k, want):
    from piaug_nav.tools.bench.mppi import largest_fitting
    tried = []

    def step_s(k):
        tried.append(k)
        return 0.05 if k <= fits_up_to else 0.2
    assert largest_fitting(step_s, 0.08, max_k) == want
    assert max(tried) <= max(max_k, 64) and all(k % 64 == 0 for k in tried)
