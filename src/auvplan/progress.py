"""Progress bars for long work on a terminal (rich), kept out of the computing code.

`learning_progress` shows a bar while the mission adapter trains a model-free learner
(Q-learning, Dyna-Q) with many learning steps: one bar per adapter call, over the learner's
steps. The adapter itself takes no progress callback, so for the duration of the ``with``
block the learner functions that :mod:`auvplan.adapter.adapter` calls are wrapped in ones
that pass the learners' own ``progress`` argument (:mod:`auvplan.mdp.learners`: it does not
change the results). Outside the block nothing is changed; if the adapter no longer calls
the learners by those names, there is simply no bar.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    from rich.console import Console

__all__ = ["LEARNERS", "MIN_LEARNING_STEPS", "learning_progress", "wants_learning_progress"]

#: The adapter's learning algorithms and the names under which the adapter calls them.
LEARNERS: dict[str, str] = {"q_learning": "q_learning", "dyna_q": "dyna_q"}

#: A bar is shown for learning runs of at least this many steps per adapter call.
MIN_LEARNING_STEPS = 1_000_000


def wants_learning_progress(algorithm: str, learning_steps: int) -> bool:
    """Whether a run with these adapter settings is worth a learning progress bar."""
    return algorithm in LEARNERS and learning_steps >= MIN_LEARNING_STEPS


@contextlib.contextmanager
def learning_progress(console: Console, min_steps: int = MIN_LEARNING_STEPS) -> Iterator[None]:
    """Show a rich progress bar on `console` for each learner run of `min_steps` or more
    steps made by the mission adapter inside the block. The bar disappears at the end."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
    )

    from auvplan.adapter import adapter as adapter_mod

    originals = {
        name: getattr(adapter_mod, name)
        for name in LEARNERS.values()
        if callable(getattr(adapter_mod, name, None))
    }
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    )
    calls = 0

    def wrap(name: str, learner: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(learner)
        def run(*args: Any, **kwargs: Any) -> Any:
            nonlocal calls
            n_steps = int(kwargs.get("n_steps") or 0)
            if n_steps < min_steps or kwargs.get("progress") is not None:
                return learner(*args, **kwargs)
            calls += 1
            task = progress.add_task(f"{name}, adapter call {calls}", total=n_steps)

            def report(done: int) -> None:
                progress.update(task, completed=done)

            try:
                return learner(*args, progress=report, **kwargs)
            finally:
                progress.remove_task(task)

        return run

    with progress:
        for name, learner in originals.items():
            setattr(adapter_mod, name, wrap(name, learner))
        try:
            yield
        finally:
            for name, learner in originals.items():
                setattr(adapter_mod, name, learner)
