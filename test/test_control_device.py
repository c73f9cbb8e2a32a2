"""mppi_node's ``device`` parameter: a name it knows, and a CUDA device the machine has."""

import pytest
import torch

from piaug_nav.core.control.controller import ControllerConfig, pick_device
from piaug_nav.core.errors import UserError


@pytest.mark.parametrize('name', ['tpu', 'gpu', 'cuda:', 'cuda:x', 'CPU', ' cpu', ''])
def test_an_unknown_device_name_is_a_config_error(name):
    with pytest.raises(ValueError, match='device must be auto, cpu, cuda or cuda:N'):
        ControllerConfig(device=name)


@pytest.mark.parametrize('name', ['auto', 'cpu', 'cuda', 'cuda:0', 'cuda:12'])
def test_known_device_names_are_accepted(name):
    assert ControllerConfig(device=name).device == name


def test_auto_is_cuda_only_where_cuda_is_available(monkeypatch):
    monkeypatch.setattr(torch.cuda, 'is_available', lambda: False)
    assert pick_device('auto') == 'cpu' and pick_device('cpu') == 'cpu'
    monkeypatch.setattr(torch.cuda, 'is_available', lambda: True)
    assert pick_device('auto') == 'cuda'


def test_cuda_without_cuda_says_so_in_one_line(monkeypatch):
    monkeypatch.setattr(torch.cuda, 'is_available', lambda: False)
    with pytest.raises(UserError, match='device cuda: CUDA is not available on this '
                                        'machine') as info:
        pick_device('cuda')
    assert '\n' not in str(info.value) and 'set device to auto or cpu' in str(info.value)


def test_a_cuda_index_the_machine_lacks_is_refused(monkeypatch):
    monkeypatch.setattr(torch.cuda, 'is_available', lambda: True)
    monkeypatch.setattr(torch.cuda, 'device_count', lambda: 1)
    assert pick_device('cuda:0') == 'cuda:0'
    with pytest.raises(UserError, match=r'device cuda:1: this machine has 1 CUDA device\(s\)'):
        pick_device('cuda:1')
