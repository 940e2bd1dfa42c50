"""Early stopping on validation loss, and the learning-rate schedule that listens to it.

`EarlyStopping` keeps the best-validation weights, the epoch they came from and the count of
epochs without an improvement (`patience`); its state is plain data, saved in a checkpoint's
training state so a resumed run stops where the uninterrupted one would. `make_scheduler`
builds the learning-rate schedule of a `TrainConfig`: "none" (the paper's fixed rate),
"plateau" (multiply by `lr_factor` after `lr_patience` epochs without a better validation
loss: the rate shrinks as the run approaches its early stop) or "cosine" (from lr to
lr * lr_factor over the epoch ceiling).
"""

from __future__ import annotations

import copy
from typing import Any

import torch
import torch.nn as nn

__all__ = ["EarlyStopping", "make_scheduler", "step_scheduler"]


class EarlyStopping:
    """Best validation loss so far, its weights and epoch, and epochs since (`bad_epochs`)."""

    KEYS = ("epoch", "best_loss", "best_state", "bad_epochs", "history")

    def __init__(self, patience: int | None, min_delta: float = 1e-6):
        self.patience, self.min_delta = patience, float(min_delta)
        self.state: dict[str, Any] = {"epoch": 0, "best_loss": float("inf"), "best_state": None, "bad_epochs": 0,
                                      "history": []}

    def load(self, ts: dict) -> None:
        """Continue from a checkpoint's training state."""
        self.state = {k: ts[k] for k in self.KEYS if k in ts}
        if "best_epoch" in ts:
            self.state["best_epoch"] = ts["best_epoch"]

    def update(self, val_loss: float, model: nn.Module, epoch: int) -> bool:
        """Record epoch `epoch` (1-based); True when it is the best so far (its weights are kept)."""
        if val_loss < self.state["best_loss"] - self.min_delta:
            self.state["best_loss"], self.state["bad_epochs"] = val_loss, 0
            self.state["best_state"] = copy.deepcopy(model.state_dict())
            self.state["best_epoch"] = epoch
            return True
        self.state["bad_epochs"] += 1
        return False

    def end_epoch(self, record: dict) -> None:
        self.state["history"].append(record)
        self.state["epoch"] = int(record["epoch"])

    def should_stop(self, validating: bool) -> bool:
        return validating and self.patience is not None and self.state["bad_epochs"] >= self.patience

    def restore_best(self, model: nn.Module) -> None:
        if self.state["best_state"] is not None:
            model.load_state_dict(self.state["best_state"])

    @property
    def best_epoch(self) -> int:
        return int(self.state.get("best_epoch", self.state["epoch"]))


def make_scheduler(opt: torch.optim.Optimizer, schedule: str, epochs: int, factor: float, patience: int):
    """The learning-rate schedule of a config (None for "none")."""
    if schedule == "plateau":
        return torch.optim.lr_scheduler.ReduceLROnPlateau(opt, mode="min", factor=factor, patience=patience,
                                                          threshold=1e-6, threshold_mode="abs")
    if schedule == "cosine":
        base = opt.param_groups[0]["lr"]
        return torch.optim.lr_scheduler.CosineAnnealingLR(opt, T_max=max(1, epochs), eta_min=base * factor)
    return None


def step_scheduler(scheduler, val_loss: float | None) -> None:
    """One epoch's step: the plateau schedule needs the validation loss (and does nothing without one)."""
    if scheduler is None:
        return
    if isinstance(scheduler, torch.optim.lr_scheduler.ReduceLROnPlateau):
        if val_loss is not None:
            scheduler.step(val_loss)
    else:
        scheduler.step()
