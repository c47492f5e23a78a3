"""A study's trials: the grid × the draws × the repeats, each with a stable identity and seed.

Draw k of a distribution axis comes from ``numpy.random.default_rng([axis seed, k])``: it does
not depend on how many trials run (``--trials N`` takes the first N of the same list) nor on the
other axes, and it is the same at every grid point (common random numbers: each controller of
a grid meets the same sampled worlds). Trials are ordered draw by draw, then grid point, then
repeat, so the first N of a study cover every grid point of the first draws.

A trial's identity is a hash of the base scenario (its name, and its description's content),
the fixed settings, the trial's parameters and its repeat index: resuming a study skips the
trials whose identity is already in its table.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from typing import Any, NamedTuple

import numpy as np

from hybridctl.budget import check_count
from hybridctl.studies.keys import Assignment, BaseScenario, plain
from hybridctl.studies.spec import Axis, Study

__all__ = ["TrialSpec", "axis_seed", "expand", "stable_int", "trial_identity"]


class TrialSpec(NamedTuple):
    """One trial of a study."""

    trial_id: str
    """Stable identity: a hash of the scenario, the fixed settings, the parameters, the repeat."""
    position: int
    """Position in the study's list of trials."""
    sample: int
    """Draw index of the distribution axes."""
    repeat: int
    """Repeat index."""
    seed: int
    """The trial's seed (the sensor noise's): from the study's seed, the draw and the repeat."""
    params: dict[str, Any]
    """Axis column → value (a grid value, a draw, or a scale factor)."""
    assignments: tuple[Assignment, ...]
    """The axes' assignments (after the study's fixed settings)."""


def stable_int(*parts: Any) -> int:
    """A non-negative 31-bit integer from a hash of ``parts`` (the same on every machine)."""
    text = json.dumps([plain(p) for p in parts], sort_keys=True, default=str)
    return int(hashlib.sha256(text.encode()).hexdigest()[:8], 16) & 0x7FFFFFFF


def axis_seed(study: Study, axis: Axis) -> int:
    """The axis's own seed, or one derived from the study's seed and the key path."""
    if axis.distribution is not None and axis.distribution.seed is not None:
        return axis.distribution.seed
    return stable_int("axis", study.seed, axis.path)


def trial_identity(
    base: BaseScenario, fixed: dict[str, Any], params: dict[str, Any], repeat: int
) -> str:
    """16 hex digits of a hash of what decides the trial's run."""
    text = json.dumps(
        {
            "scenario": base.identity(),
            "set": plain(fixed),
            "params": plain(params),
            "repeat": repeat,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


_BYTES_PER_TRIAL = 2048.0
"""What a trial of the list holds per axis [bytes]: its identity, parameters and assignments, an
upper bound."""


def expand(study: Study, base: BaseScenario, limit: int | None = None) -> list[TrialSpec]:
    """The study's trials, in order; the first ``limit`` of them when given."""
    grid = study.grid_axes
    sampled = study.sampled_axes
    seeds = [axis_seed(study, axis) for axis in sampled]
    points = list(itertools.product(*(axis.values or () for axis in grid)))
    total = len(points) * study.samples * study.repeats
    count = total if limit is None else min(int(limit), total)
    check_count(
        count,
        _BYTES_PER_TRIAL * max(len(study.axes), 1),
        "trials",
        f"{len(points)} grid points × samples = {study.samples} × repeats = {study.repeats}",
    )
    trials: list[TrialSpec] = []
    index = 0
    for sample in range(study.samples):
        draws = [
            axis.distribution.sample(np.random.default_rng([seed, sample]))  # type: ignore[union-attr]
            for axis, seed in zip(sampled, seeds, strict=True)
        ]
        for point in points:
            values = {axis.path: v for axis, v in zip(grid, point, strict=True)}
            values |= {axis.path: v for axis, v in zip(sampled, draws, strict=True)}
            ordered = [(axis, values[axis.path]) for axis in study.axes]
            params = {axis.column: plain(value) for axis, value in ordered}
            assignments = tuple(Assignment(axis.path, plain(v), axis.scale) for axis, v in ordered)
            for repeat in range(study.repeats):
                if index >= count:
                    return trials
                trials.append(
                    TrialSpec(
                        trial_identity(base, study.fixed, params, repeat),
                        index,
                        sample,
                        repeat,
                        stable_int("trial", study.seed, sample, repeat),
                        params,
                        assignments,
                    )
                )
                index += 1
    return trials
