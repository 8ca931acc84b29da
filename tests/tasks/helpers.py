"""Callbacks the entry-point tests inject into real runs (``+callbacks.<name>._target_=...``)."""

from __future__ import annotations

import os
import signal

import lightning as L


class KillAtStep(L.Callback):
    """SIGKILL this process once ``global_step`` reaches ``step`` (a run dying mid-epoch)."""

    def __init__(self, step: int):
        self.step = int(step)

    def on_train_batch_end(self, trainer, *args, **kwargs) -> None:
        if trainer.global_step >= self.step:
            os.kill(os.getpid(), signal.SIGKILL)


class FailAtStart(L.Callback):
    """Raise at the start of training (a failing sweep job)."""

    def __init__(self, message: str = "deliberate failure"):
        self.message = message

    def on_train_start(self, trainer, pl_module) -> None:
        raise RuntimeError(self.message)


class KillOnceAtStep(L.Callback):
    """SIGKILL this process once ``global_step`` reaches ``step``, the first time only (a marker
    file records the kill) and only where ``value == only`` (e.g. one job of a sweep)."""

    def __init__(self, step: int, marker: str, value=None, only=None):
        self.step, self.marker = int(step), str(marker)
        self.active = only is None or str(value) == str(only)

    def on_train_batch_end(self, trainer, *args, **kwargs) -> None:
        if self.active and trainer.global_step >= self.step and not os.path.exists(self.marker):
            open(self.marker, "w").close()
            os.kill(os.getpid(), signal.SIGKILL)


class FailUnlessMarked(L.Callback):
    """Raise at the start of training while the marker file does not exist, where ``value ==
    only`` (one job of a sweep fails until the test creates the marker)."""

    def __init__(self, marker: str, value=None, only=None):
        self.marker = str(marker)
        self.active = only is None or str(value) == str(only)

    def on_train_start(self, trainer, pl_module) -> None:
        if self.active and not os.path.exists(self.marker):
            raise RuntimeError("deliberate failure (until the marker exists)")
