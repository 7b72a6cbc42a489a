"""Success rates with 95 % Wilson score intervals, and outcome counts, from trial rows.

The Wilson interval (Wilson 1927) stays inside [0, 1] and keeps close to its nominal coverage
for the small trial counts of a batch (20 per object), where the normal approximation fails.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from softsim.task.batch import wilson_interval
from softsim.task.trial import OUTCOMES


@dataclass(frozen=True)
class ObjectSuccess:
    """One object's success rate and its 95 % Wilson interval."""

    object: str
    trials: int
    successes: int

    @property
    def rate(self) -> float:
        return self.successes / self.trials if self.trials else math.nan

    @property
    def interval(self) -> tuple[float, float]:
        return wilson_interval(self.successes, self.trials)


def success_table(rows: list[dict[str, str]]) -> list[ObjectSuccess]:
    """Per-object successes over trials (objects in order of first appearance), then ``all``."""
    objects = list(dict.fromkeys(row["object"] for row in rows))
    table = [ObjectSuccess(name, sum(row["object"] == name for row in rows),
                           sum(row["object"] == name and row["outcome"] == "success" for row in rows))
             for name in objects]
    table.append(ObjectSuccess("all", len(rows), sum(row["outcome"] == "success" for row in rows)))
    return table


def outcome_counts(rows: list[dict[str, str]]) -> dict[str, dict[str, int]]:
    """Counts of each outcome per object: {object: {outcome: n}} (every known outcome present)."""
    counts: dict[str, dict[str, int]] = {}
    for row in rows:
        per_object = counts.setdefault(row["object"], dict.fromkeys(OUTCOMES, 0))
        per_object[row["outcome"]] = per_object.get(row["outcome"], 0) + 1
    return counts
