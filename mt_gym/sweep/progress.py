"""The terminal progress of a sweep: one line per event with the trials running, done, stopped
early and failed, and the best score so far (a Ray Tune callback; ray is imported only by
:func:`make_progress`)."""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import IO, Any

__all__: list[str] = []  # internal to the package


class ProgressState:
    """Counts and best score of the trials of one Tune experiment (no ray needed).

    Parameters
    ----------
    total : int
        Trials to run in this experiment.
    metric : str
        Key of the trials' results that ranks them.
    mode : str
        ``min`` or ``max``.
    stream : file, optional
        Where the lines go (standard output).
    """

    def __init__(self, total: int, metric: str, mode: str, stream: IO[str] | None = None) -> None:
        self.total, self.metric, self.mode = total, metric, mode
        self.stream = stream if stream is not None else sys.stdout
        self.running: set[str] = set()
        self.done = self.failed = self.stopped = 0
        self.best: tuple[float, str] | None = None
        self.t0 = time.perf_counter()

    def line(self, event: str) -> str:
        """The progress line after ``event``."""
        pending = self.total - len(self.running) - self.done - self.failed - self.stopped
        best = "–" if self.best is None else f"{self.best[0]:.5g} ({self.best[1]})"
        return (f"[{time.perf_counter() - self.t0:7.1f} s] {event} | running {len(self.running)}, "
                f"done {self.done}, stopped {self.stopped}, failed {self.failed}, pending "
                f"{max(pending, 0)} | best {self.metric} {best}")

    def emit(self, event: str) -> None:
        """Print the progress line after ``event``."""
        print(self.line(event), file=self.stream, flush=True)

    def score(self, name: str, result: dict[str, Any]) -> None:
        """Update the best score with a trial's result."""
        value = result.get(self.metric)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            return
        better = self.best is None or (value < self.best[0] if self.mode == "min"
                                       else value > self.best[0])
        if better:
            self.best = (float(value), name)


def make_progress(state: ProgressState, name_of: Callable[[Any], str],
                  on_stopped: Callable[[Any], None] | None = None,
                  error_of: Callable[[Any], str] | None = None) -> Any:
    """A ``ray.tune.Callback`` that keeps ``state`` and prints a line on each event.

    Parameters
    ----------
    state : ProgressState
    name_of : callable
        Tune trial -> the sweep's trial id.
    on_stopped : callable, optional
        Called with a Tune trial that ended before its final report (stopped early).
    error_of : callable, optional
        Tune trial -> its error message, for a failed trial.
    """
    from ray.tune import Callback

    class SweepProgress(Callback):
        def on_trial_start(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            state.running.add(trial.trial_id)
            state.emit(f"started {name_of(trial)}")

        def on_trial_result(self, iteration: int, trials: list, trial: Any, result: dict,
                            **info: Any) -> None:
            state.score(name_of(trial), result)
            if not result.get("done_trial"):
                state.emit(f"report {name_of(trial)} {state.metric} "
                           f"{result.get(state.metric, math.nan):.5g}")

        def on_trial_complete(self, iteration: int, trials: list, trial: Any,
                              **info: Any) -> None:
            state.running.discard(trial.trial_id)
            last = trial.last_result or {}
            if last.get("done_trial"):
                state.done += 1
                state.emit(f"done {name_of(trial)} ({state.metric} "
                           f"{last.get(state.metric, math.nan):.5g})")
            else:
                state.stopped += 1
                if on_stopped is not None:
                    on_stopped(trial)
                state.emit(f"stopped early {name_of(trial)}")

        def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any) -> None:
            state.running.discard(trial.trial_id)
            state.failed += 1
            message = error_of(trial) if error_of is not None else "see its record"
            state.emit(f"FAILED {name_of(trial)}: {message}")

    return SweepProgress()
