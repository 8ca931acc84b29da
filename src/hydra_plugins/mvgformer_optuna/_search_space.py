"""Hydra's sweep syntax as an Optuna search space, and a trial's parameters back as overrides.

``choice(a, b)`` / ``a,b`` -> categorical; ``range(start, stop[, step])`` -> integers from
``start`` to the last value before ``stop``, as Hydra's basic sweeper and Python's ``range``
count them (a float range -> categorical of its values); ``interval(low, high)`` -> uniform
float, ``tag(log, interval(...))`` -> log-uniform; any other value is fixed (passed to every
job). The overrides of a job keep the order of the command, so a resumed trial is launched with
exactly the overrides it started with.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from hydra._internal.grammar.utils import escape_special_characters
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, IntervalSweep, Override, RangeSweep
from optuna.distributions import BaseDistribution, CategoricalDistribution, FloatDistribution, IntDistribution


@dataclass
class SearchSpace:
    """The searched and fixed overrides, in command order: key element (``+a.b``) -> a
    distribution or the fixed value as written. Optuna's parameter name is the key element."""

    items: Dict[str, Union[BaseDistribution, str]] = field(default_factory=dict)

    @property
    def distributions(self) -> Dict[str, BaseDistribution]:
        return {k: v for k, v in self.items.items() if isinstance(v, BaseDistribution)}

    @property
    def fixed(self) -> Dict[str, str]:
        return {k: v for k, v in self.items.items() if not isinstance(v, BaseDistribution)}

    def overrides(self, params: Mapping[str, Any]) -> List[str]:
        """A job's overrides: each item in command order, a searched one with its value in
        ``params`` (one that ``params`` lacks is left out: the job gets the config's value);
        parameters of ``params`` outside this space (a resumed trial of an older space) last."""
        out = []
        for key, value in self.items.items():
            if not isinstance(value, BaseDistribution):
                out.append(f"{key}={value}")
            elif key in params:
                out.append(f"{key}={format_value(params[key])}")
        out += [f"{key}={format_value(params[key])}" for key in sorted(params) if key not in self.items]
        return out


def format_value(value: Any) -> str:
    """A parameter value as Hydra's override grammar reads it back (``0.0003``, ``true``, ``a\\ b``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, (int, float)):
        return repr(value)
    return escape_special_characters(str(value))


def distribution(override: Override) -> Union[BaseDistribution, str]:
    """The Optuna distribution of one sweep override, or its value string for a fixed one."""
    if not override.is_sweep_override():
        return override.get_value_element_as_str()
    key, value = override.get_key_element(), override.value()
    if isinstance(value, RangeSweep) and value.shuffle:
        raise ValueError(
            f"hydra.sweeper.params '{key}': shuffle() has no meaning for a sampler; use choice() or range()"
        )
    if isinstance(value, RangeSweep):
        values = list(override.sweep_iterator())
        if not values:
            raise ValueError(f"hydra.sweeper.params '{key}': {override.get_value_element_as_str()} is empty")
        if all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            return IntDistribution(min(values), max(values), step=abs(int(value.step)))
        return CategoricalDistribution(values)
    if isinstance(value, ChoiceSweep):
        return CategoricalDistribution(list(override.sweep_iterator()))
    if isinstance(value, IntervalSweep):
        return FloatDistribution(float(value.start), float(value.end), log="log" in value.tags)
    raise ValueError(
        f"hydra.sweeper.params '{key}': {override.get_value_element_as_str()} is not a search space "
        "(use choice(), range(), interval() or tag(log, interval()))"
    )


def parse_search_space(overrides: Sequence[str], parser: Optional[OverridesParser] = None) -> SearchSpace:
    """``key=value`` strings (``hydra.sweeper.params`` first, then the command's) -> the space;
    a key given twice keeps its first position and its last value (the command wins)."""
    parser = parser or OverridesParser.create()
    space = SearchSpace()
    for override in parser.parse_overrides(list(overrides)):
        space.items[override.get_key_element()] = distribution(override)
    return space
