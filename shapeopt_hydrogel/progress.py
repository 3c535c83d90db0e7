"""Progress bars for the study's stages: one tqdm bar per stage on stderr, or nothing.

The optimizers report every accepted iteration through their ``callback(state)``; a
:class:`StageProgress` turns those into a bar that advances per iteration and shows the
energy, so a long confined solve is visibly alive.  With ``enabled=False`` every method is a
no-op, so the pipeline code is the same with and without bars.
"""

import sys
import time

__all__ = ["StageProgress"]


class StageProgress:
    """A progress bar for one stage (a context manager).

    Parameters
    ----------
    description : str
        The stage's name, shown left of the bar.
    total : int, optional
        Expected number of steps (an iteration cap: the bar jumps to the end when the stage
        finishes early, e.g. when a solver converges).
    enabled : bool
        ``False`` shows nothing.
    unit : str
        What a step is (``"it"``: an iteration; a flow's bar counts time, ``"tau"``).
    """

    def __init__(self, description, total=None, enabled=True, unit="it"):
        self.description = description
        self.unit = unit
        self.total = total
        self.enabled = bool(enabled)
        self._bar = None
        self._count = 0
        self.started = None
        self.seconds = 0.0

    def __enter__(self):
        self.started = time.perf_counter()
        if self.enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, desc=self.description, file=sys.stderr, leave=True,
                             dynamic_ncols=True, unit=self.unit)
        return self

    def update(self, n=1, **postfix):
        """Advance by ``n`` steps; ``postfix`` values are shown after the bar."""
        self._count += n
        if self._bar is not None:
            self._bar.update(n)
            if postfix:
                self._bar.set_postfix(postfix, refresh=False)

    def callback(self, state):
        """An optimizer callback: one step per accepted iteration, showing the energy."""
        self.update(1, energy=f"{state.energy:.8g}", active=state.active)

    def __exit__(self, exc_type, exc, tb):
        self.seconds = time.perf_counter() - self.started
        if self._bar is not None:
            if exc_type is None and self.total is not None and self._count < self.total:
                # a converged solver stops before its cap: show the stage as done
                self._bar.total = self._count
                self._bar.refresh()
            self._bar.close()
        return False
