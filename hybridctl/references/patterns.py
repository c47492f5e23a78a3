r"""Paths of the tool point on a surface: raster, spiral, Lissajous figure and waypoints.

Each pattern is drawn in the surface's own coordinates (u, v) [m] about a centre on it and put
on the surface by a :class:`~hybridctl.references.surface_chart.SurfaceChart` (the tangent plane
at the centre, projected along its normal: exact on a plane, lengths kept to first order on a
curved surface; see that module for what the map preserves). A pattern gives, at any t [s], the
point x_d (3,) [m] on the surface with ẋ_d and ẍ_d (:meth:`SurfacePath.at`), its
:attr:`~SurfacePath.duration` [s] and a :meth:`~SurfacePath.describe` for the metadata; it is a
function of t returning x_d, so :class:`~hybridctl.references.task_space.TaskSpaceReference`
takes it where it takes ``circle_path`` or ``line_path`` (and its duration as ``t_end``).

Every pattern starts at rest and ends at rest, and its velocity and acceleration are continuous
throughout (the path is C²): the raster, the spiral and the Lissajous figure are curves X(τ)
run at their cruise speed, started and stopped by the ramped clock of
:func:`~hybridctl.references.timing.ramped_clock` (dτ/dt rises 0 → 1 over ``ramp`` [s] by the
quintic S and falls back at the end); the waypoints are a quintic spline through them at their
times. Before t = 0 a pattern holds its first point, after its duration its last.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from constraints import Surface
from hybridctl.exceptions import InvalidParameterError
from hybridctl.references.surface_chart import PathSample, PlanarSample, SurfaceChart
from hybridctl.references.timing import check_ramp, ramped_clock

__all__ = ["Lissajous", "Raster", "Spiral", "SurfacePath", "Waypoints"]

TURN_TIME = 15.0 / 8.0
"""A raster's turn lasts T = TURN_TIME · spacing / speed [s]: its speed at mid-turn is then the
cruise speed (module docstring of :class:`Raster`)."""

TURN_OVERSHOOT = 0.3125 * TURN_TIME
"""How far a raster's turn goes past the end of its lines, in line spacings (≈ 0.586)."""


def _number(value: Any, what: str, unit: str, *, allow_zero: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if not math.isfinite(number) or number < 0.0 or (number == 0.0 and not allow_zero):
        wanted = "a finite number ≥ 0" if allow_zero else "a finite positive number"
        raise InvalidParameterError(f"{what} must be {wanted} [{unit}]; got {value!r}")
    return number


def _angle(value: Any, what: str) -> float:
    """``value`` as a finite angle [rad]; else InvalidParameterError naming ``what``."""
    try:
        angle = float(value)
    except (TypeError, ValueError):
        angle = math.nan
    if not math.isfinite(angle):
        raise InvalidParameterError(f"{what} must be a finite angle [rad]; got {value!r}")
    return angle


class SurfacePath(ABC):
    """A path of the tool point drawn in a chart's (u, v) and mapped onto its surface.

    A subclass gives the planar path (:meth:`planar`) and its :attr:`duration`; the point on the
    surface and its derivatives follow from the chart (:meth:`at`, :meth:`sample`).
    """

    kind: str = "path"
    """The pattern's name in :meth:`describe`."""

    def __init__(self, chart: SurfaceChart) -> None:
        self._chart = chart

    @abstractmethod
    def planar(self, t: float) -> PlanarSample:
        """(u, v) (2,) [m] at time t [s], with its first two time derivatives."""

    @property
    @abstractmethod
    def duration(self) -> float:
        """The time [s] at which the tool comes to rest at the pattern's end."""

    @property
    def chart(self) -> SurfaceChart:
        """The chart the pattern is drawn in."""
        return self._chart

    def at(self, t: float) -> PathSample:
        """x_d (3,) [m] on the surface at t [s], with ẋ_d [m/s] and ẍ_d [m/s²]."""
        return self._chart.map(self.planar(float(t)))

    def __call__(self, t: float) -> np.ndarray:
        """x_d(t) (3,) [m]: the pattern as the path function a task-space reference takes."""
        return self._chart.point(self.planar(float(t)).p)

    def sample(self, times: Any) -> PathSample:
        """:meth:`at` at every time of ``times`` (N,) [s]: each field (N, 3)."""
        samples = [self.at(float(t)) for t in np.asarray(times, dtype=float).reshape(-1)]
        return PathSample(*(np.array(field) for field in zip(*samples, strict=True)))

    def _parameters(self) -> dict[str, Any]:
        return {}

    def describe(self) -> dict[str, Any]:
        """The pattern's kind, parameters, duration and chart, JSON-serialisable."""
        return {
            "kind": self.kind,
            **self._parameters(),
            "duration": self.duration,
            "chart": self._chart.describe(),
        }


class _RampedPath(SurfacePath):
    """A curve X(τ) on [0, nominal] run at its cruise speed through the ramped clock."""

    def __init__(self, chart: SurfaceChart, ramp: float, nominal: float) -> None:
        super().__init__(chart)
        self.ramp = _number(ramp, f"{type(self).__name__} ramp", "s")
        check_ramp(self.ramp, nominal)
        self._nominal = nominal

    @abstractmethod
    def _curve(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """X(τ), X'(τ), X''(τ) (2,) each, τ ∈ [0, nominal] [s]."""

    @property
    def duration(self) -> float:
        """The nominal time plus the ramp [s] (half a ramp lost at each end)."""
        return self._nominal + self.ramp

    def planar(self, t: float) -> PlanarSample:
        clock = ramped_clock(t, self.ramp, self._nominal)
        p, dp, ddp = self._curve(clock.tau)
        return PlanarSample(p, dp * clock.rate, ddp * clock.rate**2 + dp * clock.acceleration)


class Raster(_RampedPath):
    r"""A boustrophedon over a width × height rectangle centred on the chart's centre.

    Lines along u, ``spacing`` apart in v, from v = −(n − 1) s / 2 upwards, the first run
    towards +u from u = −w/2, every other one back: n = ⌊h / s⌋ + 1 lines, so that every point
    of the rectangle is within s/2 of a line (the lines are centred in it, leaving less than s/2
    at each side). A line is run at the constant ``speed`` V; between two lines the tool turns
    without stopping on a quintic U-turn of duration T = (15/8) s / V, x = (t − t_0) / T,

    .. math::

        u = ±\bigl(w/2 + V T (x − 2x^3 + x^4)\bigr), \qquad v = v_k + s\,S(x),

    whose position, velocity (±V, 0) and acceleration (0) match the lines at both ends (the
    path is C² at every corner), whose speed at mid-turn is V (and never below 0.887 V), whose
    acceleration is at most 2.0 V²/s (that of a half circle across the same spacing, which
    would jump to it from 0), and which goes :data:`TURN_OVERSHOOT` s (≈ 0.59 s) past the line
    ends, outside the rectangle. Started and stopped by the ramp.

    Args:
        surface: the surface the raster is drawn on.
        center: the rectangle's centre (3,) [m] (moved onto the surface).
        width: w, the length of a line along u [m].
        height: h, the extent across the lines along v [m] (0: one line).
        spacing: s, the distance between lines [m].
        speed: V, the tool's speed along a line [m/s].
        u_axis: the direction of the lines (3,), projected on the tangent plane (the chart's).
        ramp: the time to speed up from rest and to slow down at the end [s].

    Raises:
        InvalidParameterError: a size, speed or ramp not a finite positive number, a ramp longer
            than the raster's run, a raster beyond what the chart can map.
    """

    kind = "raster"

    def __init__(
        self,
        surface: Surface,
        center: Any,
        width: float,
        height: float,
        spacing: float,
        speed: float,
        *,
        u_axis: Any = None,
        ramp: float = 0.5,
    ) -> None:
        self.width = _number(width, "Raster width", "m")
        self.height = _number(height, "Raster height", "m", allow_zero=True)
        self.spacing = _number(spacing, "Raster spacing", "m")
        self.speed = _number(speed, "Raster speed", "m/s")
        n = math.floor(self.height / self.spacing + 1e-9) + 1
        self._offsets = (np.arange(n) - 0.5 * (n - 1)) * self.spacing
        self._line_time = self.width / self.speed
        self._turn_time = TURN_TIME * self.spacing / self.speed
        nominal = n * self._line_time + (n - 1) * self._turn_time
        super().__init__(SurfaceChart(surface, center, u_axis), ramp, nominal)

    @property
    def line_offsets(self) -> np.ndarray:
        """v of each line (n,) [m], in the order they are run (a copy)."""
        return self._offsets.copy()

    def _curve(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        period = self._line_time + self._turn_time
        last = len(self._offsets) - 1
        k = min(int(tau // period), last)
        local = tau - k * period
        sign = 1.0 if k % 2 == 0 else -1.0
        V, half = self.speed, 0.5 * self.width
        if k == last or local <= self._line_time:
            local = min(local, self._line_time)
            return (
                np.array([sign * (V * local - half), self._offsets[k]]),
                np.array([sign * V, 0.0]),
                np.zeros(2),
            )
        T, s = self._turn_time, self.spacing
        x = (local - self._line_time) / T
        x2 = x * x
        g, dg, ddg = x - 2.0 * x2 * x + x2 * x2, 1.0 - 6.0 * x2 + 4.0 * x2 * x, 12.0 * (x2 - x)
        S = x2 * x * (10.0 - 15.0 * x + 6.0 * x2)
        dS, ddS = 30.0 * x2 * (1.0 - x) ** 2, 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
        return (
            np.array([sign * (half + V * T * g), self._offsets[k] + s * S]),
            np.array([sign * V * dg, s / T * dS]),
            np.array([sign * V / T * ddg, s / (T * T) * ddS]),
        )

    def _parameters(self) -> dict[str, Any]:
        return {
            "width": self.width,
            "height": self.height,
            "spacing": self.spacing,
            "speed": self.speed,
            "ramp": self.ramp,
            "lines": len(self._offsets),
            "turn_time": self._turn_time,
            "turn_overshoot": TURN_OVERSHOOT * self.spacing,
        }


class Spiral(_RampedPath):
    r"""An Archimedean spiral r = r_in + b θ, b = pitch / 2π, out from ``inner_radius`` to
    ``outer_radius`` at the constant tangential ``speed`` V (in the chart's plane).

    Its arc length from r_in is σ(r) = F(r) − F(r_in) with

    .. math::

        F(ρ) = \frac{1}{2b}\Bigl(ρ \sqrt{ρ^2 + b^2} + b^2 \operatorname{asinh}(ρ / b)\Bigr),

    and the point reached at nominal time τ solves σ(r) = V τ (Newton from
    √(r_in² + 2 b V τ), which F's convexity makes monotone); then θ = (r − r_in)/b,
    θ̇ = V / √(r² + b²), ṙ = b θ̇, θ̈ = −V r ṙ / (r² + b²)^{3/2}, r̈ = b θ̈, so that ‖ṗ‖ = V
    exactly between the ramps. It turns counter-clockwise about the normal (from ê_u to ê_v),
    starting at the angle ``phase`` from ê_u.

    Args:
        surface: the surface the spiral is drawn on.
        center: its centre (3,) [m] (moved onto the surface).
        inner_radius: r_in ≥ 0 [m].
        outer_radius: r_out > r_in [m].
        pitch: the distance between successive turns [m].
        speed: V [m/s].
        phase: the starting angle [rad].
        u_axis: ê_u's direction (3,) (the chart's).
        ramp: the time to speed up from rest and to slow down at the end [s].

    Raises:
        InvalidParameterError: a radius, pitch, speed or ramp out of its range, a spiral beyond
            what the chart can map.
    """

    kind = "spiral"

    def __init__(
        self,
        surface: Surface,
        center: Any,
        inner_radius: float,
        outer_radius: float,
        pitch: float,
        speed: float,
        *,
        phase: float = 0.0,
        u_axis: Any = None,
        ramp: float = 0.5,
    ) -> None:
        self.inner_radius = _number(inner_radius, "Spiral inner_radius", "m", allow_zero=True)
        self.outer_radius = _number(outer_radius, "Spiral outer_radius", "m")
        if not self.outer_radius > self.inner_radius:
            raise InvalidParameterError(
                f"Spiral outer_radius = {self.outer_radius:g} m must exceed inner_radius = "
                f"{self.inner_radius:g} m"
            )
        self.pitch = _number(pitch, "Spiral pitch", "m")
        self.speed = _number(speed, "Spiral speed", "m/s")
        self.phase = _angle(phase, "Spiral phase")
        self._b = self.pitch / (2.0 * math.pi)
        self._start = self._arc(self.inner_radius)
        self._length = self._arc(self.outer_radius) - self._start
        super().__init__(SurfaceChart(surface, center, u_axis), ramp, self._length / self.speed)

    @property
    def length(self) -> float:
        """The spiral's length in the chart's plane [m]."""
        return self._length

    def _arc(self, r: float) -> float:
        b = self._b
        return 0.5 * (r * math.sqrt(r * r + b * b) + b * b * math.asinh(r / b)) / b

    def radius(self, tau: float) -> float:
        """r [m] at the nominal time τ [s] (σ(r) = V τ by Newton, the class docstring)."""
        b, r_in = self._b, self.inner_radius
        sigma = min(max(self.speed * tau, 0.0), self._length)
        target = self._start + sigma
        r = math.sqrt(r_in * r_in + 2.0 * b * sigma)
        for _ in range(60):
            step = (self._arc(r) - target) * b / math.sqrt(r * r + b * b)
            r -= step
            if abs(step) <= 1e-15 * (1.0 + r):
                break
        return min(max(r, r_in), self.outer_radius)

    def _curve(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        b, V = self._b, self.speed
        r = self.radius(tau)
        alpha = self.phase + (r - self.inner_radius) / b
        q = math.sqrt(r * r + b * b)
        dtheta = V / q
        dr = b * dtheta
        ddtheta = -V * r * dr / (q * q * q)
        ddr = b * ddtheta
        radial = np.array([math.cos(alpha), math.sin(alpha)])
        across = np.array([-radial[1], radial[0]])
        return (
            r * radial,
            dr * radial + r * dtheta * across,
            (ddr - r * dtheta * dtheta) * radial + (2.0 * dr * dtheta + r * ddtheta) * across,
        )

    def _parameters(self) -> dict[str, Any]:
        return {
            "inner_radius": self.inner_radius,
            "outer_radius": self.outer_radius,
            "pitch": self.pitch,
            "speed": self.speed,
            "phase": self.phase,
            "ramp": self.ramp,
            "length": self.length,
        }


class Lissajous(_RampedPath):
    r"""A Lissajous figure u = a sin(2π f_u τ + δ), v = b sin(2π f_v τ) about the centre, run for
    ``duration`` [s] (the ramps included; nominal time τ from the ramped clock).

    Args:
        surface: the surface the figure is drawn on.
        center: its centre (3,) [m] (moved onto the surface).
        a: the amplitude along u [m].
        b: the amplitude along v [m].
        frequency_u: f_u [Hz].
        frequency_v: f_v [Hz].
        duration: the run, from rest to rest [s] (≥ twice the ramp).
        phase: δ [rad].
        u_axis: ê_u's direction (3,) (the chart's).
        ramp: the time to speed up from rest and to slow down at the end [s].

    Raises:
        InvalidParameterError: an amplitude, frequency, duration or ramp out of its range, a
            figure beyond what the chart can map.
    """

    kind = "lissajous"

    def __init__(
        self,
        surface: Surface,
        center: Any,
        a: float,
        b: float,
        frequency_u: float,
        frequency_v: float,
        duration: float,
        *,
        phase: float = 0.0,
        u_axis: Any = None,
        ramp: float = 0.5,
    ) -> None:
        self.a = _number(a, "Lissajous a", "m", allow_zero=True)
        self.b = _number(b, "Lissajous b", "m", allow_zero=True)
        self.frequency_u = _number(frequency_u, "Lissajous frequency_u", "Hz")
        self.frequency_v = _number(frequency_v, "Lissajous frequency_v", "Hz")
        total = _number(duration, "Lissajous duration", "s")
        self.phase = _angle(phase, "Lissajous phase")
        ramp = _number(ramp, "Lissajous ramp", "s")
        if not total >= 2.0 * ramp:
            raise InvalidParameterError(
                f"Lissajous duration = {total:g} s must be at least twice its ramp = {ramp:g} s "
                "(to speed up and slow down)"
            )
        super().__init__(SurfaceChart(surface, center, u_axis), ramp, total - ramp)

    def _curve(self, tau: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        wu, wv = 2.0 * math.pi * self.frequency_u, 2.0 * math.pi * self.frequency_v
        su, cu = math.sin(wu * tau + self.phase), math.cos(wu * tau + self.phase)
        sv, cv = math.sin(wv * tau), math.cos(wv * tau)
        return (
            np.array([self.a * su, self.b * sv]),
            np.array([self.a * wu * cu, self.b * wv * cv]),
            np.array([-self.a * wu * wu * su, -self.b * wv * wv * sv]),
        )

    def _parameters(self) -> dict[str, Any]:
        return {
            "a": self.a,
            "b": self.b,
            "frequency_u": self.frequency_u,
            "frequency_v": self.frequency_v,
            "phase": self.phase,
            "ramp": self.ramp,
        }


_AT_REST = ([(1, np.zeros(2)), (2, np.zeros(2))], [(1, np.zeros(2)), (2, np.zeros(2))])
"""Zero velocity and acceleration at both ends of the waypoints' spline."""


class Waypoints(SurfacePath):
    r"""Through every waypoint at its time, from rest to rest, on a C⁴ quintic spline.

    The (u, v) of the waypoints are interpolated by the quintic spline (B-spline of degree 5,
    :func:`scipy.interpolate.make_interp_spline`) through p_i at t_i with zero velocity and
    acceleration at t_0 and t_n: the tool passes through p_i at t_i exactly, its velocity and
    acceleration are continuous everywhere (the spline is C⁴ inside, and at rest with zero
    acceleration at both ends), and it does not stop at the inner waypoints. Two waypoints give
    the quintic p_0 + (p_1 − p_0) S((t − t_0)/(t_1 − t_0)). Like any interpolating spline it may
    swing past the straight segments where the times are very uneven.

    Args:
        surface: the surface the waypoints are on.
        center: the chart's centre (3,) [m] (moved onto the surface).
        points: (n, 2) (u, v) [m] in the chart, or (n, 3) points [m] (on the surface: each is
            passed exactly; off it, its (u, v) = [ê_u ê_v]ᵀ (x − c) is), n ≥ 2.
        times: t_i (n,) [s], increasing, t_0 ≥ 0 (the tool waits at p_0 until t_0); or
        speeds: the mean speed of each segment along its chord in (u, v) [m/s], one for all or
            (n − 1,): t_0 = 0 and t_{i+1} = t_i + ‖p_{i+1} − p_i‖ / speed_i.
        u_axis: ê_u's direction (3,) (the chart's).

    Raises:
        InvalidParameterError: not exactly one of ``times`` and ``speeds``, points of the wrong
            shape or not finite, times not increasing, a speed not positive or a segment of
            zero length with a speed, a waypoint beyond what the chart can map.
    """

    kind = "waypoints"

    def __init__(
        self,
        surface: Surface,
        center: Any,
        points: Any,
        times: Any = None,
        speeds: Any = None,
        *,
        u_axis: Any = None,
    ) -> None:
        super().__init__(SurfaceChart(surface, center, u_axis))
        try:
            given = np.asarray(points, dtype=float)
        except (TypeError, ValueError):
            given = np.full((0, 0), np.nan)
        if given.ndim != 2 or given.shape[1] not in (2, 3) or given.shape[0] < 2:
            raise InvalidParameterError(
                f"Waypoints points must be (n, 2) (u, v) or (n, 3) points [m] with n ≥ 2; got "
                f"shape {given.shape}"
            )
        if not np.isfinite(given).all():
            raise InvalidParameterError(f"Waypoints points must be finite; got {given.tolist()}")
        planar = given if given.shape[1] == 2 else self.chart.coordinates(given)
        self._points = planar
        self._times = self._schedule(planar, times, speeds)
        from scipy.interpolate import make_interp_spline  # imported here: keeps the start fast

        self._spline = make_interp_spline(self._times, planar, k=5, bc_type=_AT_REST)
        self._velocity = self._spline.derivative(1)
        self._acceleration = self._spline.derivative(2)
        for point in planar:  # every waypoint must be mappable (raises otherwise)
            self.chart.point(point)

    @staticmethod
    def _schedule(points: np.ndarray, times: Any, speeds: Any) -> np.ndarray:
        n = points.shape[0]
        if (times is None) == (speeds is None):
            raise InvalidParameterError(
                "Waypoints needs exactly one of times (one per waypoint [s]) and speeds (one per "
                f"segment, or one for all [m/s]); got {'both' if times is not None else 'neither'}"
            )
        if times is not None:
            try:
                values = np.asarray(times, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                values = np.full(0, np.nan)
            if values.shape != (n,) or not np.isfinite(values).all():
                raise InvalidParameterError(
                    f"Waypoints times must be {n} finite numbers [s], one per waypoint; got "
                    f"{times!r}"
                )
            if values[0] < 0.0 or (np.diff(values) <= 0.0).any():
                raise InvalidParameterError(
                    f"Waypoints times must start at t ≥ 0 and increase strictly [s]; got "
                    f"{values.tolist()}"
                )
            return values
        try:
            rates = np.broadcast_to(np.asarray(speeds, dtype=float).reshape(-1), (n - 1,))
        except (TypeError, ValueError):
            rates = np.full(n - 1, np.nan)
        if not (np.isfinite(rates).all() and (rates > 0.0).all()):
            raise InvalidParameterError(
                f"Waypoints speeds must be one or {n - 1} finite positive numbers [m/s]; got "
                f"{speeds!r}"
            )
        chords = np.linalg.norm(np.diff(points, axis=0), axis=1)
        if (chords <= 0.0).any():
            i = int(np.argmax(chords <= 0.0))
            raise InvalidParameterError(
                f"Waypoints {i} and {i + 1} are the same point: a segment of zero length has no "
                "time at a speed; give times, or remove the repeated waypoint"
            )
        return np.concatenate([[0.0], np.cumsum(chords / rates)])

    @property
    def times(self) -> np.ndarray:
        """t_i (n,) [s], when the tool is at each waypoint (a copy)."""
        return self._times.copy()

    @property
    def points(self) -> np.ndarray:
        """The waypoints' (u, v) (n, 2) [m] in the chart (a copy)."""
        return self._points.copy()

    @property
    def duration(self) -> float:
        """t_n [s], when the tool reaches the last waypoint and stops."""
        return float(self._times[-1])

    def planar(self, t: float) -> PlanarSample:
        if t <= self._times[0] or t >= self._times[-1]:
            p = self._points[0] if t <= self._times[0] else self._points[-1]
            return PlanarSample(p.copy(), np.zeros(2), np.zeros(2))
        return PlanarSample(
            np.asarray(self._spline(t), dtype=float),
            np.asarray(self._velocity(t), dtype=float),
            np.asarray(self._acceleration(t), dtype=float),
        )

    def _parameters(self) -> dict[str, Any]:
        return {"points": self._points.tolist(), "times": self._times.tolist()}
