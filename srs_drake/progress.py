"""Progress of long commands on stderr: counted steps, elapsed time and an estimate.

``StepProgress(total, label)`` is called with a message at the start of each step; it
shows ``label: k/total`` with the elapsed time and tqdm's estimate of the time left
(from the mean duration of the steps so far), and the current step's message.
"""

from __future__ import annotations

import sys

from tqdm import tqdm


class StepProgress:
    """A tqdm bar over ``total`` steps; ``progress(message)`` starts the next step."""

    def __init__(self, total: int, label: str):
        self._bar = tqdm(total=total, desc=label, unit="step", file=sys.stderr,
                         dynamic_ncols=True, mininterval=0.5, leave=True,
                         bar_format="{desc}: {n_fmt}/{total_fmt} steps [{elapsed} elapsed, "
                                    "about {remaining} left]{postfix}")
        self._started = False

    def __call__(self, message: str) -> None:
        self._bar.set_postfix_str(message, refresh=False)
        if self._started:
            self._bar.update(1)  # the previous step is done (shown at most every 0.5 s)
        else:
            self._bar.refresh()
        self._started = True

    def close(self, message: str = "done") -> None:
        self._bar.set_postfix_str(message, refresh=False)
        if self._started:
            self._bar.update(1)
        self._bar.close()

    def __enter__(self) -> StepProgress:
        return self

    def __exit__(self, kind, value, traceback) -> None:
        self.close("done" if kind is None else "stopped")
