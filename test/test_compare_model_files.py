"""tools/compare_model_files.py: a file against itself and against another network."""

from helpers.scripts import load_tool

from piaug_nav.core import paths

cm = load_tool('compare_model_files')


def test_the_same_file_does_not_differ_and_another_one_does():
    piaug, vanilla = (str(paths.models_dir() / f'{m}.pt') for m in ('piaug', 'vanilla'))
    assert cm.rollout_difference(piaug, piaug, k=8, t=5) == (0.0, 0.0)
    everything, position = cm.rollout_difference(piaug, vanilla, k=8, t=5)
    assert everything >= position > 1e-4  # two trained networks predict differently
    tanh, sigmoid = cm.op_costs(16, repeats=3)
    assert tanh > 0 and sigmoid > 0
