"""Data-parallel training with torch.distributed, started by ``torchrun`` (or not at all).

``torchrun --nproc_per_node N`` sets RANK / WORLD_SIZE / LOCAL_RANK; :func:`setup` then joins
the process group (gloo on CPU, nccl on GPU). Every process draws the same global batch from
the same seeded generator and takes its own contiguous share (:func:`shard`); DDP averages the
gradients, so N processes take the same steps as one with the whole batch.
"""

import os
from typing import List, NamedTuple, Optional

import torch

from piaug_nav.core.errors import UserError


class Dist(NamedTuple):
    """This process's place: rank, number of processes, device."""

    rank: int
    world: int
    device: torch.device

    @property
    def main(self) -> bool:
        """Return whether this is rank 0 (it logs, checkpoints and exports)."""
        return self.rank == 0


def setup() -> Dist:
    """Join the torchrun process group if there is one; return this process's place."""
    world = int(os.environ.get('WORLD_SIZE', '1'))
    if world <= 1:
        return Dist(0, 1, torch.device('cuda' if torch.cuda.is_available() else 'cpu'))
    import torch.distributed as dist
    local = int(os.environ.get('LOCAL_RANK', '0'))
    if torch.cuda.is_available():
        torch.cuda.set_device(local)
        device, backend = torch.device('cuda', local), 'nccl'
    else:
        device, backend = torch.device('cpu'), 'gloo'
    if not dist.is_initialized():
        dist.init_process_group(backend)
    return Dist(dist.get_rank(), dist.get_world_size(), device)


def teardown(place: Dist) -> None:
    """Leave the process group."""
    if place.world > 1:
        import torch.distributed as dist
        if dist.is_initialized():
            dist.destroy_process_group()


def shard(batch: int, place: Dist) -> slice:
    """Return this process's contiguous share of a global batch of ``batch`` items."""
    size = batch // place.world
    return slice(place.rank * size, (place.rank + 1) * size)


def all_reduce_sum(values: torch.Tensor, place: Dist) -> torch.Tensor:
    """Return the sum of ``values`` over all processes (itself with one process)."""
    if place.world > 1:
        import torch.distributed as dist
        values = values.to(place.device)
        dist.all_reduce(values)
        values = values.cpu()
    return values


def raise_together(error: Optional[BaseException], place: Dist) -> None:
    """Raise on every process when any process failed; ``error`` is this one's (or None).

    A UserError on one process only (a damaged batch of its shard, its non-finite loss) would
    leave the others in their next collective until gloo or NCCL noticed the dead peer: a
    RuntimeError traceback instead of the one line. One all-reduce of a flag per call (none
    with one process); the processes without an error of their own raise one that says so.
    """
    if place.world > 1:
        failed = int(all_reduce_sum(torch.tensor([float(error is not None)]), place).item())
        if failed and error is None:
            raise UserError(f'stopped with the other processes: {failed} of {place.world} '
                            'failed (their error above)')
    if error is not None:
        raise error


def barrier(place: Dist) -> None:
    """Wait for every process."""
    if place.world > 1:
        import torch.distributed as dist
        dist.barrier()


def torchrun_args(nproc: int, argv: List[str]) -> List[str]:
    """Return torchrun's arguments that run ``piaug <argv>`` in ``nproc`` processes."""
    return ['--standalone', f'--nproc_per_node={nproc}', '-m', 'piaug_nav', *argv]
