"""Training on several processes (``torchrun``): rank and world size, sharing rank 0's decisions,
stopping every rank together on a non-finite loss, and the loss wrapped for DistributedDataParallel."""

from __future__ import annotations

import torch
from torch import nn

from ..models.base import Batch, LatentModel


def rank_and_world() -> tuple[int, int]:
    """``(rank, world size)`` under ``torchrun`` (``torch.distributed`` initialised), else ``(0, 1)``."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def broadcast(value):
    import torch.distributed as dist

    shared = [value]
    dist.broadcast_object_list(shared, src=0)
    return shared[0]


def finite_on_every_rank(loss: torch.Tensor, world: int) -> bool:
    """Whether ``loss`` is finite on every process: all stop together, where one rank raising
    alone would leave the others waiting for its gradient in the all-reduce."""
    finite = torch.isfinite(loss.detach()).to(torch.float32).reshape(1)
    if world > 1:
        import torch.distributed as dist

        dist.all_reduce(finite, op=dist.ReduceOp.MIN)
    return bool(finite.item() > 0)


class _Loss(nn.Module):
    """The model's loss as ``forward``, so that DistributedDataParallel averages its gradients."""

    def __init__(self, model: LatentModel):
        super().__init__()
        self.model = model

    def forward(self, frames: torch.Tensor, actions: torch.Tensor, beta: float):
        return self.model.loss(Batch(frames, actions), beta)


def loss_fn(model: LatentModel, world: int):
    if world == 1:
        return lambda batch, beta: model.loss(batch, beta)
    from torch.nn.parallel import DistributedDataParallel

    ddp = DistributedDataParallel(_Loss(model))
    return lambda batch, beta: ddp(batch.frames, batch.actions, beta)


def mean_over_ranks(sums: dict[str, float], world: int) -> dict[str, float]:
    """The epoch's metric sums averaged over every rank's share of the batches."""
    if world == 1:
        return sums
    import torch.distributed as dist

    keys = sorted(sums)
    total = torch.tensor([sums[k] for k in keys], dtype=torch.float64)
    dist.all_reduce(total)
    return {k: float(v) / world for k, v in zip(keys, total, strict=True)}


def barrier(world: int) -> None:
    if world > 1:
        import torch.distributed as dist

        dist.barrier()
