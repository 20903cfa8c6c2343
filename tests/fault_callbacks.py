"""A Lightning callback that kills its own process at a given optimiser step (fault tests)."""

import os

import lightning as L


class KillAt(L.Callback):
    """Send ``sig`` (9 = SIGKILL, 2 = SIGINT) to this process once ``global_step`` reaches ``step``."""

    def __init__(self, step: int, sig: int = 9):
        self.step, self.sig = int(step), int(sig)

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        if trainer.global_step >= self.step:
            os.kill(os.getpid(), self.sig)
