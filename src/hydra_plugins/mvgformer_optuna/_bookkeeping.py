"""What a study resumed in its storage still has to run (pure functions of its trials).

- A ``RUNNING`` trial found when the sweep starts was interrupted (its sweep died): it is
  launched again under its own number, with its own parameters, and told when it ends; it is
  never replaced by a new trial. (One sweep process per study: the study lives in its sweep
  directory.)
- ``n_trials`` is the study's total: ``trials_to_ask`` is what is missing once the interrupted
  trials are finished; ``WAITING`` (enqueued) trials are handed out by ``ask`` first.
- The sampler's seed is offset by the trials already in the study, so a resumed search does not
  draw the sequence of its first session again.
"""

from __future__ import annotations

from typing import List, Optional, Sequence

import optuna
from optuna.trial import FrozenTrial, TrialState


def interrupted_trials(study: optuna.Study) -> List[FrozenTrial]:
    """The study's ``RUNNING`` trials, by number."""
    return sorted(study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)), key=lambda t: t.number)


def trials_to_ask(study: optuna.Study, n_trials: int) -> int:
    """How many trials to ask for so the study holds ``n_trials`` (every state but WAITING counts;
    never negative)."""
    counted = [t for t in study.get_trials(deepcopy=False) if t.state != TrialState.WAITING]
    return max(0, int(n_trials) - len(counted))


def sampler_seed(seed: Optional[int], trials: Sequence[FrozenTrial]) -> Optional[int]:
    """``seed + len(trials)`` (``None``: an unseeded sampler)."""
    return None if seed is None else int(seed) + len(trials)
