"""One training run across processes: the small pieces `perception.training.train` needs under torchrun.

`curlbot train` started by `torchrun --nproc_per_node N` (or `python -m torch.distributed.run`)
finds RANK / WORLD_SIZE / LOCAL_RANK in its environment; `init_from_env` then joins the process
group (NCCL when CUDA is available, one GPU per local rank; gloo on CPU). During training:

- every rank draws the same epoch permutation (same seed) and takes its `shard` of it, with
  `torch.utils.data.DistributedSampler` semantics: padded by repeating its head to a multiple of
  the world size, rank r takes positions r, r + N, ... (disjoint shards, equal lengths, so every
  rank runs the same number of steps);
- each rank's batch is `rank_batch_size` = ceil(batch / N), so one optimiser step sees about the
  configured global batch, and DistributedDataParallel (`wrap`) averages the gradients;
- validation, early stopping (the decision is broadcast from rank 0), temperature fitting,
  checkpoints, logging and progress bars happen on rank 0 only.

Without those variables (or with WORLD_SIZE=1) everything is a no-op and training is the
single-process trainer, bit for bit.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
import torch.distributed as dist
import torch.nn as nn

from reasoning.errors import ConfigError

__all__ = ["DistContext", "init_from_env", "current", "is_rank0", "shard", "rank_batch_size", "wrap",
           "all_sum", "broadcast_flag", "barrier", "shutdown", "BACKENDS"]

#: torch.distributed backends a run may use: NCCL on CUDA, Gloo on CPU.
BACKENDS = ("nccl", "gloo")


@dataclass(frozen=True)
class DistContext:
    """This process's place in the run: rank, world size, local rank, backend and device."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0
    backend: str | None = None
    device: torch.device = torch.device("cpu")

    @property
    def active(self) -> bool:
        return self.world_size > 1

    @property
    def is_rank0(self) -> bool:
        return self.rank == 0


def init_from_env(backend: str | None = None) -> DistContext:
    """Join the process group described by torchrun's RANK / WORLD_SIZE / LOCAL_RANK (no-op when absent).

    `backend` None picks "nccl" when CUDA is available (device cuda:LOCAL_RANK), else "gloo" (CPU).
    The rendezvous address comes from MASTER_ADDR / MASTER_PORT, which torchrun sets.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return DistContext()
    try:
        rank, local = int(os.environ["RANK"]), int(os.environ.get("LOCAL_RANK", "0"))
    except (KeyError, ValueError):
        raise ConfigError(f"WORLD_SIZE={world} but RANK={os.environ.get('RANK')!r}; start the run with torchrun, "
                          "which sets RANK, LOCAL_RANK, MASTER_ADDR and MASTER_PORT") from None
    backend = backend or ("nccl" if torch.cuda.is_available() else "gloo")
    if backend not in BACKENDS:
        raise ConfigError(f"distributed backend {backend!r}; expected 'nccl' (GPU) or 'gloo' (CPU)")
    if backend == "nccl":
        if not torch.cuda.is_available() or local >= torch.cuda.device_count():
            raise ConfigError(f"backend nccl needs a GPU for local rank {local}; this node has "
                              f"{torch.cuda.device_count()} (use gloo on CPU)")
        torch.cuda.set_device(local)
    if not dist.is_initialized():
        dist.init_process_group(backend=backend, rank=rank, world_size=world)
    return current()


def current() -> DistContext:
    """The context of this process: the initialised process group's, else a single process."""
    if not (dist.is_available() and dist.is_initialized()):
        return DistContext()
    backend = str(dist.get_backend())
    local = int(os.environ.get("LOCAL_RANK", "0"))
    device = torch.device(f"cuda:{local}") if backend == "nccl" else torch.device("cpu")
    return DistContext(dist.get_rank(), dist.get_world_size(), local, backend, device)


def is_rank0() -> bool:
    """True in a single process and on rank 0 of a distributed run."""
    return current().is_rank0


def shard(indices: Sequence[int] | np.ndarray, ctx: DistContext) -> np.ndarray:
    """This rank's part of `indices` (DistributedSampler, drop_last=False): pad with the head, stride N."""
    idx = np.asarray(indices)
    if not ctx.active or len(idx) == 0:
        return idx
    total = math.ceil(len(idx) / ctx.world_size) * ctx.world_size
    reps = math.ceil(total / len(idx))
    padded = np.concatenate([idx] * reps)[:total]
    return padded[ctx.rank:total:ctx.world_size]


def rank_batch_size(batch_size: int, ctx: DistContext) -> int:
    """Per-rank batch so that the N ranks together step on about `batch_size` examples."""
    return max(1, math.ceil(batch_size / ctx.world_size)) if ctx.active else batch_size


def wrap(model: nn.Module, ctx: DistContext) -> nn.Module:
    """`model` on this rank's device, inside DistributedDataParallel when the run is distributed."""
    model.to(ctx.device)
    if not ctx.active:
        return model
    ids = [ctx.device.index] if ctx.device.type == "cuda" else None
    return nn.parallel.DistributedDataParallel(model, device_ids=ids)


def all_sum(values: Sequence[float], ctx: DistContext) -> list[float]:
    """Element-wise sum of `values` over the ranks (every rank must call it)."""
    if not ctx.active:
        return [float(v) for v in values]
    t = torch.tensor([float(v) for v in values], dtype=torch.float64, device=ctx.device)
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return t.cpu().tolist()


def broadcast_flag(flag: bool, ctx: DistContext) -> bool:
    """Rank 0's `flag` on every rank (e.g. its early-stopping decision; every rank must call it)."""
    if not ctx.active:
        return bool(flag)
    t = torch.tensor([1 if flag else 0], dtype=torch.int64, device=ctx.device)
    dist.broadcast(t, src=0)
    return bool(t.item())


def barrier(ctx: DistContext) -> None:
    if ctx.active:
        dist.barrier()


def shutdown() -> None:
    """Leave the process group (no-op when none)."""
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()
