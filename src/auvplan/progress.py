"""Progress bars for long work on a terminal (rich), kept out of the computing code.

`learning_progress` is a context manager giving a progress factory for
:func:`auvplan.sim.runner.run_mission`: the mission adapter asks it for one callback per
learning run (Q-learning, Dyna-Q) and the learner reports its steps to it, which show as a
rich progress bar that disappears at the end. The results do not depend on it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from rich.console import Console

__all__ = ["LEARNERS", "MIN_LEARNING_STEPS", "learning_progress", "wants_learning_progress"]

#: The adapter's learning algorithms.
LEARNERS = ("q_learning", "dyna_q")

#: A bar is shown for learning runs of at least this many steps per adapter call.
MIN_LEARNING_STEPS = 1_000_000


def wants_learning_progress(algorithm: str, learning_steps: int) -> bool:
    """Whether a run with these adapter settings is worth a learning progress bar."""
    return algorithm in LEARNERS and learning_steps >= MIN_LEARNING_STEPS


@contextlib.contextmanager
def learning_progress(
    console: Console,
) -> Iterator[Callable[[str, int], Callable[[int], None]]]:
    """A rich progress display on `console`; yields the factory the adapter calls with a
    label and a number of steps, getting the callback that advances that run's bar."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    )

    def factory(label: str, total: int) -> Callable[[int], None]:
        task = progress.add_task(label, total=total)

        def report(done: int) -> None:
            progress.update(task, completed=done)
            if done >= total:
                progress.remove_task(task)

        return report

    with progress:
        yield factory
