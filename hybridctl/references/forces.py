r"""Desired constraint forces λ_d(t): constant, ramp, approach with a pre-load, steps, per waypoint
segment, or any function of t.

One shape for every kind: a :class:`ForceProfile`, built by its class methods. All but
:meth:`ForceProfile.function` are levels joined by smooth transitions: λ_d holds a level, and a
transition that starts at t_i and lasts T_i moves it to the next level by the quintic S of
:mod:`~hybridctl.references.timing`,

.. math::

    λ_d(t) = λ_{i} + (λ_{i+1} − λ_{i})\, S\!\left(\frac{t − t_i}{T_i}\right), \qquad
    t_i ≤ t < t_i + T_i ,

so that λ_d, λ̇_d and λ̈_d are continuous (C²) wherever T_i > 0 (T_i = 0 is a step), and every
level is reached exactly at the end of its transition and held until the next one starts
(transitions do not overlap). No law of :mod:`hybridctl.controllers` reads λ̇_d, so a profile
gives λ_d only.

Each value is one number for every surface or one per surface (m,), in the sign of eq. (1), as
:class:`~hybridctl.references.task_space.TaskSpaceReference` takes its ``force``: with eq. (1)
the surface acts on the tool with −λ∇φ. A push F of the surfaces on the tool (a scenario file's
``force``) is the profile of F scaled by −s (:meth:`ForceProfile.scaled`, s the tool's sides of
:func:`hybridctl.world.sign.tool_sides`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from hybridctl.exceptions import InvalidParameterError
from hybridctl.references.timing import smooth_step

__all__ = ["ForceProfile"]


def _time(value: Any, what: str, *, positive: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number) or number < 0.0 or (positive and number == 0.0):
        wanted = "a finite positive number" if positive else "a finite number ≥ 0"
        raise InvalidParameterError(f"ForceProfile {what} must be {wanted} [s]; got {value!r}")
    return number


def _finite_row(value: Any) -> np.ndarray | None:
    """``value`` (one number or a sequence of them) as a non-empty, finite 1-D float array, or
    None when it is not one."""
    try:
        row = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        return None
    if row.ndim != 1 or row.size == 0 or not np.isfinite(row).all():
        return None
    return row


def _levels(values: Sequence[Any], what: str) -> np.ndarray:
    """The levels (k, s) of one number or s numbers each [N] (sizes 1 broadcast to s)."""
    rows = []
    for value in values:
        row = _finite_row(value)
        if row is None:
            raise InvalidParameterError(
                f"ForceProfile {what}: each force must be a finite number or one per surface "
                f"[N]; got {value!r}"
            )
        rows.append(row)
    sizes = {row.size for row in rows} - {1}
    if len(sizes) > 1:
        raise InvalidParameterError(
            f"ForceProfile {what}: the forces have {sorted(sizes)} entries; give one number or "
            "the same number per surface in each"
        )
    size = sizes.pop() if sizes else 1
    return np.array([np.broadcast_to(row, (size,)) for row in rows], dtype=float)


def _jsonable(levels: np.ndarray) -> list[Any]:
    return [row[0] if len(row) == 1 else row for row in levels.tolist()]


@dataclass(frozen=True, eq=False)
class ForceProfile:
    """λ_d(t) [N] (the module docstring); build one with a class method.

    Attributes:
        kind: ``constant``, ``ramp``, ``approach``, ``steps``, ``per-waypoint`` or ``function``.
        parameters: what it was built from, JSON-serialisable (:meth:`describe`).
        levels: λ_0 … λ_k (k + 1, s) [N] (none for a function).
        starts: t_i (k,) [s], when each transition starts, increasing.
        durations: T_i (k,) [s], each transition's length; t_i + T_i ≤ t_{i+1}.
        fn: λ_d(t) for a profile of kind ``function``.
        size: m, the surfaces it is bound to (:meth:`bind`); None before.
        scale: a factor (1,) or (m,) applied to every value (:meth:`scaled`); None for 1.
    """

    kind: str
    parameters: dict[str, Any]
    levels: np.ndarray = field(default_factory=lambda: np.zeros((1, 1)))
    starts: np.ndarray = field(default_factory=lambda: np.zeros(0))
    durations: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fn: Callable[[float], Any] | None = None
    size: int | None = None
    scale: np.ndarray | None = None

    def __post_init__(self) -> None:
        starts, durations = np.asarray(self.starts, float), np.asarray(self.durations, float)
        levels = np.asarray(self.levels, float)
        if self.fn is not None and not callable(self.fn):
            raise InvalidParameterError(
                f"ForceProfile.function needs a callable λ_d(t); got {self.fn!r}"
            )
        if (
            levels.ndim != 2
            or levels.shape[0] != starts.size + 1
            or starts.shape != durations.shape
        ):
            raise InvalidParameterError(
                f"ForceProfile: {levels.shape[0]} level(s) need {levels.shape[0] - 1} "
                f"transition(s); got {starts.size} start(s) and {durations.size} duration(s)"
            )
        if not (np.isfinite(levels).all() and np.isfinite(starts).all()):
            raise InvalidParameterError("ForceProfile: the levels and times must be finite")
        if (durations < 0.0).any() or not np.isfinite(durations).all():
            raise InvalidParameterError(
                f"ForceProfile: transitions must last ≥ 0 s; got {durations.tolist()}"
            )
        ends = starts[:-1] + durations[:-1]
        overlapping = np.flatnonzero(starts[1:] < ends)
        if overlapping.size:
            i = int(overlapping[0])
            raise InvalidParameterError(
                f"ForceProfile ({self.kind}): the transition at t = {starts[i + 1]:g} s starts "
                f"before the one at t = {starts[i]:g} s (lasting {durations[i]:g} s) has ended: "
                "space them by at least the transition time, or shorten it"
            )
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "starts", starts)
        object.__setattr__(self, "durations", durations)

    @classmethod
    def constant(cls, value: Any) -> ForceProfile:
        """λ_d = ``value`` [N] at all times."""
        levels = _levels([value], "constant")
        return cls("constant", {"value": _jsonable(levels)[0]}, levels)

    @classmethod
    def ramp(
        cls, value: Any, duration: float, *, start: float = 0.0, initial: Any = 0.0
    ) -> ForceProfile:
        """``initial`` until ``start`` [s], then to ``value`` [N] over ``duration`` [s] (C²), held.

        ``ForceProfile.ramp(F, R)`` is what :class:`TaskSpaceReference` makes of a constant F
        with ``force_ramp = R``: F · S(t / R)."""
        levels = _levels([initial, value], "ramp")
        start, duration = _time(start, "ramp start"), _time(duration, "ramp duration")
        initial_value, final = _jsonable(levels)
        parameters = {
            "value": final,
            "duration": duration,
            "start": start,
            "initial": initial_value,
        }
        return cls("ramp", parameters, levels, np.array([start]), np.array([duration]))

    @classmethod
    def approach(
        cls,
        preload: Any,
        force: Any,
        start: float,
        *,
        preload_rise: float = 0.2,
        rise: float = 0.5,
    ) -> ForceProfile:
        """A light contact first, then the working force: 0 → ``preload`` [N] over
        ``preload_rise`` [s] from t = 0, held until ``start`` [s], then → ``force`` [N] over
        ``rise`` [s], held.

        Raises:
            InvalidParameterError: ``start`` before the pre-load is reached (start <
                preload_rise), or a force or time out of its range.
        """
        levels = _levels([0.0, preload, force], "approach")
        preload_rise = _time(preload_rise, "approach preload_rise")
        start, rise = _time(start, "approach start"), _time(rise, "approach rise")
        if start < preload_rise:
            raise InvalidParameterError(
                f"ForceProfile.approach: the working force's rise starts at start = {start:g} s, "
                f"before the pre-load is reached at preload_rise = {preload_rise:g} s: give "
                f"start ≥ {preload_rise:g} s"
            )
        _, preload_value, working = _jsonable(levels)
        parameters = {
            "preload": preload_value,
            "force": working,
            "start": start,
            "preload_rise": preload_rise,
            "rise": rise,
        }
        return cls(
            "approach", parameters, levels, np.array([0.0, start]), np.array([preload_rise, rise])
        )

    @classmethod
    def steps(
        cls, steps: Sequence[tuple[float, Any]], *, transition: float = 0.2, initial: Any = 0.0
    ) -> ForceProfile:
        """``initial`` [N], then at each (t_i [s], F_i [N]) of ``steps`` a move to F_i over
        ``transition`` [s] (C²; 0: a step), F_i reached at t_i + transition and held.

        Raises:
            InvalidParameterError: no step, a step not a (time, force) pair, times not
                increasing or closer than the transition.
        """
        try:
            pairs = [(float(t), force) for t, force in steps]
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"ForceProfile.steps takes (time [s], force [N]) pairs; got {steps!r}"
            ) from None
        if not pairs:
            raise InvalidParameterError("ForceProfile.steps needs at least one (time, force) step")
        times = np.array([_time(t, "steps time") for t, _ in pairs])
        transition = _time(transition, "steps transition")
        if (np.diff(times) <= 0.0).any():
            raise InvalidParameterError(
                f"ForceProfile.steps: the times must increase; got {times.tolist()}"
            )
        levels = _levels([initial, *(force for _, force in pairs)], "steps")
        values = _jsonable(levels)
        parameters = {
            "steps": [[t, f] for t, f in zip(times.tolist(), values[1:], strict=True)],
            "transition": transition,
            "initial": values[0],
        }
        return cls("steps", parameters, levels, times, np.full(times.size, transition))

    @classmethod
    def per_waypoint(
        cls, waypoints: Any, forces: Sequence[Any], *, transition: float = 0.2, initial: Any = 0.0
    ) -> ForceProfile:
        """The force held on each waypoint segment: at each waypoint t_i but the last, a move
        to F_i (the force of segment i, from t_i to t_{i+1}) over ``transition`` [s] (C²),
        reached at t_i + transition and held to t_{i+1}; the last segment's force is kept after
        the end.

        Args:
            waypoints: a :class:`~hybridctl.references.patterns.Waypoints` path, or its times
                t_i (n,) [s].
            forces: F_i [N] (n − 1,), each one number or one per surface.
            transition: within the shortest segment [s].
            initial: λ_d before t_0 [N].

        Raises:
            InvalidParameterError: not one force per segment, a transition longer than a
                segment.
        """
        times = getattr(waypoints, "times", waypoints)
        try:
            times = np.asarray(times, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            times = np.full(0, np.nan)
        forces = list(forces)
        if times.size < 2 or len(forces) != times.size - 1:
            raise InvalidParameterError(
                f"ForceProfile.per_waypoint: {times.size} waypoint(s) make {times.size - 1} "
                f"segment(s), and {len(forces)} force(s) were given: give one per segment"
            )
        transition = _time(transition, "per_waypoint transition")
        segments = np.diff(times)
        if (segments < transition).any():
            i = int(np.argmax(segments < transition))
            raise InvalidParameterError(
                f"ForceProfile.per_waypoint: segment {i} lasts {segments[i]:g} s, shorter than "
                f"the transition = {transition:g} s: give a shorter transition"
            )
        profile = cls.steps(
            list(zip(times[:-1], forces, strict=True)), transition=transition, initial=initial
        )
        levels = profile.levels
        values = _jsonable(levels)
        parameters = {
            "times": times.tolist(),
            "forces": values[1:],
            "transition": transition,
            "initial": values[0],
        }
        return replace(profile, kind="per-waypoint", parameters=parameters)

    @classmethod
    def function(cls, fn: Callable[[float], Any]) -> ForceProfile:
        """λ_d = fn(t) [N], checked at every call: finite, one number or one per surface."""
        if not callable(fn):
            raise InvalidParameterError(
                f"ForceProfile.function needs a callable λ_d(t) [N]; got {fn!r}"
            )
        name = getattr(fn, "__qualname__", None) or repr(fn)
        return cls("function", {"function": name}, fn=fn)

    def bind(self, m: int) -> ForceProfile:
        """This profile for m surfaces: its values are (m,) (one number broadcast to each).

        Raises:
            InvalidParameterError: levels of another size than 1 or m, or a function whose
                value at t = 0 is not finite or of another size.
        """
        bound = replace(self, size=int(m))
        sizes = {self.levels.shape[1]}
        if self.scale is not None:
            sizes.add(self.scale.size)
        if self.fn is None and not sizes <= {1, m}:
            raise InvalidParameterError(
                f"the force profile ({self.kind}) gives {max(sizes)} force(s) per instant and the "
                f"constraint has m = {m} surface(s): give one number or {m}"
            )
        bound(0.0)  # a function is checked here, before a run
        return bound

    def scaled(self, factor: Any) -> ForceProfile:
        """The profile times ``factor`` (one number, or one per surface (m,)): e.g. −s for the
        multiplier of a push (the module docstring)."""
        values = _finite_row(factor)
        if values is None:
            raise InvalidParameterError(
                f"ForceProfile.scaled takes finite numbers, one or one per surface; got {factor!r}"
            )
        scale = values if self.scale is None else self.scale * values
        return replace(self, scale=scale)

    def __call__(self, t: float) -> np.ndarray:
        """λ_d(t) [N] (s,), (m,) once bound."""
        return self.sample(np.array([float(t)]))[0]

    def sample(self, times: Any) -> np.ndarray:
        """λ_d at every time of ``times`` (N,) [s]: (N, s) [N], (N, m) once bound."""
        times = np.asarray(times, dtype=float).reshape(-1)
        if self.fn is not None:
            rows = [self._evaluate(self.fn, float(t)) for t in times]
            if len({row.size for row in rows}) > 1:
                raise InvalidParameterError(
                    f"the force function {self.parameters['function']} returned "
                    f"{sorted({row.size for row in rows})} numbers at different times: it must "
                    "return the same number of forces at every t"
                )
            values = np.array(rows, dtype=float).reshape(times.size, -1)
        else:
            values = self._levels_at(times)
        if self.scale is not None:
            values = values * self.scale
        if self.size is not None and values.shape[1] != self.size:
            values = np.broadcast_to(values, (times.size, self.size)).copy()
        return values + 0.0  # −0.0 (a zero level scaled by −1) reads as 0

    def _levels_at(self, times: np.ndarray) -> np.ndarray:
        levels, starts, durations = self.levels, self.starts, self.durations
        index = np.searchsorted(starts, times, side="right")
        values = levels[index]
        moving = np.flatnonzero(index > 0)
        if moving.size:
            j = index[moving] - 1
            elapsed = times[moving] - starts[j]
            inside = elapsed < durations[j]
            if inside.any():
                rows, j = moving[inside], j[inside]
                fraction, _, _ = smooth_step(elapsed[inside] / durations[j])
                values[rows] = levels[j] + (levels[j + 1] - levels[j]) * fraction[:, None]
        return values

    def _evaluate(self, function: Callable[[float], Any], t: float) -> np.ndarray:
        """function(t), checked (the size against the bound m) and broadcast to m."""
        name = self.parameters["function"]
        raw = function(t)
        try:
            value = np.atleast_1d(np.asarray(raw, dtype=float))
        except (TypeError, ValueError):
            raise InvalidParameterError(
                f"the force function {name} returned {raw!r} at t = {t:g} s: it must return "
                "λ_d [N], one number or one per surface"
            ) from None
        wanted = {None: "one number or one per surface", 1: "one number (m = 1 surface)"}.get(
            self.size, f"one number or {self.size} (one per surface)"
        )
        if (
            value.ndim != 1
            or value.size == 0
            or (self.size is not None and value.size not in (1, self.size))
        ):
            raise InvalidParameterError(
                f"the force function {name} returned shape {np.shape(raw)} at t = {t:g} s: it "
                f"must return {wanted} [N]"
            )
        if not np.isfinite(value).all():
            raise InvalidParameterError(
                f"the force function {name} returned {value.tolist()} at t = {t:g} s: λ_d must "
                "be finite"
            )
        return value if self.size is None else np.broadcast_to(value, (self.size,))

    def describe(self) -> dict[str, Any]:
        """The profile's kind and parameters, JSON-serialisable."""
        description = {"kind": self.kind, **self.parameters}
        if self.scale is not None:
            description["scale"] = self.scale.tolist()
        return description
