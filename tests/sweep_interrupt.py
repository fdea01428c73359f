"""``python -m tests.sweep_interrupt GATE ARGS...``: ``python sweep.py ARGS...`` whose second
trial to train (one trial at a time) holds at its training start, after writing ``GATE/held``,
until the sweep is interrupted: so a test can press Ctrl-C while that trial runs, knowing it
cannot have finished (tests/test_sweep.py)."""

import os
import sys
import time

from stable_baselines3.common.callbacks import BaseCallback


class HoldSecondTraining(BaseCallback):
    """Lets the first training of the sweep run; holds the second at its start (``GATE/held``
    written) until its trial is stopped, at most ``timeout_s``."""

    def __init__(self, gate, timeout_s=600.0):
        super().__init__()
        self.gate = gate
        self.timeout_s = timeout_s

    def _on_training_start(self):
        os.makedirs(self.gate, exist_ok=True)
        first = os.path.join(self.gate, "first")
        if not os.path.exists(first):
            open(first, "w").close()
            return
        open(os.path.join(self.gate, "held"), "w").close()
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            time.sleep(0.2)

    def _on_step(self):
        return True


if __name__ == "__main__":
    import sweep

    sys.exit(sweep.main(sys.argv[2:], train_callbacks=[HoldSecondTraining(os.path.abspath(sys.argv[1]))]))
