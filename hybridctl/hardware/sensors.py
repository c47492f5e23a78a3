r"""Force sensing: what λ the controller's force feedback sees.

- :class:`IdealForceSensor`: the measurement is the current λ, solved *together* with the torque
  that depends on it. This is what the paper's algebraic law λ_r = λ_d − A_λ(λ − λ_d) needs; the
  loop then gives e_λ = δ / (1 + A_λ) (docs/paper-notes.md item 4).
- :class:`SampledForceSensor`: the measurement is the previous step's λ, optionally with a bias,
  white noise, a drift (a random walk of the bias), a resolution and a first-order low-pass
  filter :math:`y_k = y_{k-1} + α (λ_{k-1} + n_k − y_{k-1})`, α = dt / (τ_f + dt).
  With a one-sample delay the force loop is e_k = (1 − α − α A_λ) e_{k−1} + …: unstable for
  A_λ > 1 without filtering (α = 1), which is what the paper's A_λ = 10 does with a real sensor.
- :class:`WristForceSensor`: the same sampling, of a sensor at the flange that carries a tool.
  It reads the force the tool exerts on it, in its own frame, and the library turns that reading
  back into λ: zeroed in free space, the tool's weight taken out, projected on the normals
  (``docs/worlds.md``, "A tool on a wrist sensor").
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from constraints.linalg import assign, mm, mv, solve
from hybridctl.exceptions import InvalidParameterError
from hybridctl.hooks import compiled_sensor
from hybridctl.validation import is_integer

__all__ = [
    "TOOL_RADIUS",
    "ZEROING_SAMPLES",
    "ForceSensor",
    "IdealForceSensor",
    "IdealSensorRecord",
    "SampledForceSensor",
    "SampledSensorRecord",
    "SensedContact",
    "SensorState",
    "WristForceSensor",
    "WristSensorRecord",
    "contact_multipliers",
    "filter_update",
    "ideal_reading",
    "sampled_reading",
    "sensor_sample",
    "tool_motion",
    "wrist_reading",
    "wrist_sampled_reading",
]

TOOL_RADIUS = 0.03
"""The tool's rotational inertia is that of a solid sphere of this radius [m] about its centre of
mass, I = ⅖ m_t r² (an assumption: the world gives the tool's mass and centre of mass only)."""

ZEROING_SAMPLES = 100
"""Readings averaged to zero a wrist sensor in free space at the start pose [-]."""


class SensedContact(NamedTuple):
    """What a wrist sensor's reading depends on, for the step just taken (object paths)."""

    force: np.ndarray
    """The force of the surface on the tool, world frame (3,) [N]."""
    normals: np.ndarray
    """∇φ_i at the contact point (m, 3)."""
    q: np.ndarray
    """The state the force acted at (nq,)."""
    v: np.ndarray
    """(nv,)."""
    q_next: np.ndarray
    """The state after the step (nq,)."""
    v_next: np.ndarray
    """(nv,)."""


class SensorState(NamedTuple):
    """A sampled sensor's memory: the last latency + 1 samples and the filtered measurement."""

    value: np.ndarray
    """The measurement the controller reads (m,) [N]."""
    buffer: np.ndarray
    """The samples in flight (latency + 1, m) [N], a ring."""
    samples: np.ndarray
    """(samples taken,) int64."""


@njit(cache=True)
def filter_update(value: np.ndarray, alpha: float, sample: np.ndarray) -> None:
    """In place: y ← y + α (sample − y)."""
    for i in range(value.shape[0]):
        value[i] = value[i] + alpha * (sample[i] - value[i])


@njit(cache=True)
def sensor_sample(state: SensorState, alpha: float, sample: np.ndarray, resolution: float) -> None:
    """Take sample j, rounded to a multiple of ``resolution`` [N] (0: exact); the filter sees
    sample j − latency (latency = the ring's length − 1), so that the measurement after sample j
    is the filter of the samples up to j − latency."""
    buffer, count = state.buffer, state.samples
    size = buffer.shape[0]
    j = count[0]
    if resolution > 0.0:
        for i in range(sample.shape[0]):
            buffer[j % size, i] = resolution * np.round(sample[i] / resolution)
    else:
        assign(buffer[j % size], sample)
    count[0] = j + 1
    if j + 1 >= size:
        filter_update(state.value, alpha, buffer[(j + 1 - size) % size])


@njit(cache=True)
def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


@njit(cache=True)
def tool_motion(views: Any, com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""The sensor frame's rotation R = R_i R_f (3, 3) and the velocity ċ (3,) [m/s] of the
    tool's centre of mass c (in the frame) from Pinocchio's data
    (:class:`robots.robot.PinocchioViews`): with (v, ω) the parent joint's velocity in its own
    frame, :math:`\dot c = R_i (v + ω × p_f) + (R_i ω) × (R c)`."""
    R_i = np.ascontiguousarray(views.joint_rotation)
    motion = views.joint_velocity
    R = mm(R_i, np.ascontiguousarray(views.frame_rotation))
    omega = motion[3:].copy()
    local = motion[:3] + _cross(omega, views.frame_translation.copy())
    return R, mv(R_i, local) + _cross(mv(R_i, omega), mv(R, com))


@njit(cache=True)
def wrist_reading(
    force: np.ndarray,
    rotation: np.ndarray,
    com_acceleration: np.ndarray,
    tool_mass: float,
    gravity: np.ndarray,
) -> np.ndarray:
    r"""The force the tool exerts on the sensor, in the sensor's frame (3,) [N]:
    :math:`R^\top (F_c + m_t (g - a_c))`, from the tool's Newton equation
    m_t a_c = F_c + m_t g − F_s (F_c the surface's force on the tool, F_s the sensor's)."""
    return mv(rotation.T.copy(), force + tool_mass * (gravity - com_acceleration))


@njit(cache=True)
def contact_multipliers(
    reading: np.ndarray,
    rotation: np.ndarray,
    offset: np.ndarray,
    compensated_mass: float,
    gravity: np.ndarray,
    normals: np.ndarray,
) -> np.ndarray:
    r"""λ (m,) [N] from a wrist reading: zeroed, the tool's weight taken out and turned into
    the world, :math:`F = R (y - o) - \hat m_t g`, then the multipliers whose normal force
    −∇Φᵀλ is nearest F: :math:`λ = -(N N^\top)^{-1} N F`, N the normals (m, 3). The
    tangential friction, orthogonal to the normals, drops out."""
    world = mv(rotation, reading - offset) - compensated_mass * gravity
    return -solve(mm(normals, normals.T.copy()), mv(normals, world))


def _sensor_state(m: int, latency: int) -> SensorState:
    return SensorState(np.zeros(m), np.zeros((latency + 1, m)), np.zeros(1, dtype=np.int64))


class IdealSensorRecord(NamedTuple):
    """The ideal sensor as the compiled step runs it (:class:`IdealForceSensor`)."""

    value: np.ndarray
    """λ of the last step (m,) [N], what a law reads where the plant cannot solve the force
    loop; updated in place."""


class SampledSensorRecord(NamedTuple):
    """A sampled contact sensor as the compiled step runs it (:class:`SampledForceSensor`), for
    one run of n steps."""

    alpha: float
    """Filter coefficient α = dt_s / (τ_f + dt_s) at the sensor's sampling period dt_s."""
    period: int
    """Steps between two samples (1: every simulation step)."""
    bias: np.ndarray
    """Added to every sample (m,) [N] ((3,) per sensor axis on a wrist)."""
    noise: np.ndarray
    """The noise and drift added to the j-th sample (n, m) [N] ((n, 3) on a wrist), drawn
    before the run from the seed."""
    resolution: float
    """The reading's step [N]: a sample is rounded to a multiple of it (0: exact)."""
    state: SensorState
    """The samples in flight and the filter's output, updated in place."""


class WristSensorRecord(NamedTuple):
    """A wrist sensor carrying a tool as the compiled step runs it (:class:`WristForceSensor`)."""

    sampling: SampledSensorRecord
    """Its sampling, of the reading per sensor axis (``bias`` and ``noise`` (3,) and (n, 3))."""
    tool_mass: float
    """m_t [kg]."""
    tool_com: np.ndarray
    """The tool's centre of mass in the sensor's frame (3,) [m]."""
    gravity: np.ndarray
    """g (3,) [m/s²]."""
    offset: np.ndarray
    """The zeroing offset subtracted from every reading (3,) [N]."""
    compensated_mass: float
    """The tool mass whose weight the compensation takes out (m_t, or 0 without it) [kg]."""
    rotation: np.ndarray
    """R (3, 3) of the sensor's frame at the last state recorded, updated in place."""
    com_velocity: np.ndarray
    """ċ (3,) [m/s] of the tool's centre of mass there, updated in place."""


@compiled_sensor(IdealSensorRecord)
@njit(cache=True, inline="always")
def ideal_reading(sensor: IdealSensorRecord, inputs: Any) -> np.ndarray:
    """λ_meas = λ of the last step (the plant solves the force loop with the step's own λ)."""
    assign(sensor.value, inputs.lam)
    return sensor.value


@compiled_sensor(SampledSensorRecord)
@njit(cache=True, inline="always")
def sampled_reading(sensor: SampledSensorRecord, inputs: Any) -> np.ndarray:
    """At step k ≥ 1 with (k − 1) mod p = 0, sample j of λ_{k−1} + b + w_j + n_j
    (:class:`SampledForceSensor`); the filtered measurement."""
    k = inputs.k
    if k > 0 and (k - 1) % sensor.period == 0:
        j = sensor.state.samples[0]
        sample = inputs.lam + sensor.bias + sensor.noise[j]
        sensor_sample(sensor.state, sensor.alpha, sample, sensor.resolution)
    return sensor.state.value


@compiled_sensor(WristSensorRecord)
@njit(cache=True, inline="always")
def wrist_sampled_reading(sensor: WristSensorRecord, inputs: Any) -> np.ndarray:
    """A wrist sensor at step k: sample j of step k − 1's contact force, rotation and tool
    acceleration (:class:`WristForceSensor`), then the frame's motion at state k recorded for
    the next sample; the filtered measurement."""
    sampling, k = sensor.sampling, inputs.k
    period = sampling.period
    if k % period != 0 and (k - 1) % period != 0:
        return sampling.state.value
    rotation, velocity = tool_motion(inputs.views, sensor.tool_com)
    if k > 0 and (k - 1) % period == 0:
        j = sampling.state.samples[0]
        acceleration = (velocity - sensor.com_velocity) / inputs.dt
        reading = wrist_reading(
            inputs.contact_force, sensor.rotation, acceleration, sensor.tool_mass, sensor.gravity
        )
        reading = reading + sampling.bias + sampling.noise[j]
        if sampling.resolution > 0.0:
            for i in range(3):
                reading[i] = sampling.resolution * np.round(reading[i] / sampling.resolution)
        sample = contact_multipliers(
            reading,
            sensor.rotation,
            sensor.offset,
            sensor.compensated_mass,
            sensor.gravity,
            inputs.normals,
        )
        sensor_sample(sampling.state, sampling.alpha, sample, 0.0)
    if k % period == 0:
        assign(sensor.rotation, rotation)
        assign(sensor.com_velocity, velocity)
    return sampling.state.value


class ForceSensor:
    """Base class: :meth:`measure` returns λ_meas (m,) or None for the joint solve."""

    kind = "sensor"
    bias_items = "one per constraint"
    """What a list of biases gives one value for."""

    def reset(self, m: int, dt: float) -> None:
        """Prepare for a run with m constraint forces at step dt [s]."""

    def measure(self) -> np.ndarray | None:
        """The measurement available to the controller at this step."""
        return None

    def update(self, lam: np.ndarray, contact: SensedContact | None = None) -> None:
        """Record the constraint force of the step just taken (and, for a sensor that reads
        more than λ, what it depends on)."""

    def compiled_sensor(self, n: int, m: int) -> tuple[Any, ...] | None:
        """The sensor's compiled form for a run of n steps with m forces, after :meth:`reset`:
        a record whose kernel :func:`hybridctl.hooks.compiled_sensor` links; None where it has
        none (the default: a user's own sensor runs in Python)."""
        return None

    def describe(self) -> dict[str, Any]:
        return {"kind": self.kind}


class IdealForceSensor(ForceSensor):
    """λ_meas = λ at the same instant, solved jointly with the torque."""

    kind = "ideal"

    def compiled_sensor(self, n: int, m: int) -> tuple[Any, ...] | None:
        if type(self) is not IdealForceSensor:
            return None
        return IdealSensorRecord(np.zeros(m))


class SampledForceSensor(ForceSensor):
    r"""A force sensor sampled every ``period`` steps, with latency, bias, drift, noise, a
    resolution and a filter.

    At step k ≥ 1 with (k − 1) mod p = 0 it takes sample j = (k − 1)/p of the force of the
    previous step, :math:`s_j = Q(λ_{k−1} + b + w_j + n_j)`, with n_j white noise of standard
    deviation σ_n, w_j the drift, a random walk :math:`w_j = w_{j−1} + σ_w \sqrt{dt_s}\, ξ_j`
    (w_0 = 0, ξ_j standard normal), and Q the rounding to a multiple of the resolution; the
    measurement is the first-order filter :math:`y ← y + α (s_{j−L} − y)` of the samples L
    (``latency``) samples old, α = dt_s/(τ_f + dt_s) with dt_s = p·dt. With the defaults (p = 1,
    L = 0, no bias) the controller sees the filtered force of the previous step.

    Args:
        noise: σ_n, standard deviation of additive white noise [N].
        filter_time_constant: τ_f of the first-order filter [s]; 0 for none.
        seed: seed of the noise generator.
        period: simulation steps between two samples.
        latency: samples between a sample and the filter seeing it.
        bias: added to every sample [N] (scalar or (m,)).
        drift: σ_w of the bias's random walk [N/√s]; 0 for none.
        resolution: the reading's step [N]; 0 for exact.
    """

    kind = "sampled"

    def __init__(
        self,
        noise: float = 0.0,
        filter_time_constant: float = 0.0,
        seed: int = 0,
        *,
        period: int = 1,
        latency: int = 0,
        bias: Any = 0.0,
        drift: float = 0.0,
        resolution: float = 0.0,
    ) -> None:
        for name, value, unit in (
            ("noise", noise, "N"),
            ("drift", drift, "N/√s"),
            ("resolution", resolution, "N"),
        ):
            if not (np.isfinite(value) and value >= 0):
                raise InvalidParameterError(f"{name} must be ≥ 0 [{unit}]; got {value}")
        if not (np.isfinite(filter_time_constant) and filter_time_constant >= 0):
            raise InvalidParameterError(
                f"filter_time_constant must be ≥ 0 [s]; got {filter_time_constant}"
            )
        for name, value in (("period", period), ("latency", latency)):
            if not is_integer(value) or value < 0:
                raise InvalidParameterError(f"{name} must be an integer ≥ 0; got {value!r}")
        if period < 1:
            raise InvalidParameterError(f"period must be ≥ 1 step; got {period}")
        bias_array = np.atleast_1d(np.asarray(bias, dtype=float))
        if not np.isfinite(bias_array).all():
            raise InvalidParameterError(f"bias must be finite [N]; got {bias!r}")
        self.noise = float(noise)
        self.drift, self.resolution = float(drift), float(resolution)
        self.filter_time_constant = float(filter_time_constant)
        self.seed = int(seed)
        self.period, self.latency, self.bias = int(period), int(latency), bias_array
        self.alpha = 1.0
        self._state = _sensor_state(1, self.latency)
        self._bias = bias_array
        self._rng = np.random.default_rng(seed)
        self._drift_rng = np.random.default_rng([seed, 1])
        self._steps = 0
        self._walk = np.zeros(1)
        self._sample_dt = 0.0

    def reset(self, m: int, dt: float) -> None:
        self._state = _sensor_state(m, self.latency)
        try:
            self._bias = np.broadcast_to(self.bias, (m,)).astype(float)
        except ValueError:
            raise InvalidParameterError(
                f"bias must be a scalar or have {m} entries ({self.bias_items}); "
                f"got {self.bias.tolist()}"
            ) from None
        self._rng = np.random.default_rng(self.seed)
        self._drift_rng = np.random.default_rng([self.seed, 1])
        self._steps = 0
        self._walk = np.zeros(m)
        sample_dt = self.period * dt
        self._sample_dt = sample_dt
        self.alpha = sample_dt / (self.filter_time_constant + sample_dt)

    def _errors(self, samples: int, m: int, first: bool) -> np.ndarray:
        """n_j + w_j for the next ``samples`` samples (samples, m) [N], ``first`` where they
        start with sample 0 (w_0 = 0); the noise and the drift's steps come from generators of
        their own, so that both paths draw the same values."""
        noise = (
            self._rng.normal(0.0, self.noise, (samples, m))
            if self.noise > 0
            else np.zeros((samples, m))
        )
        if self.drift > 0:
            size = self.drift * np.sqrt(self._sample_dt)
            steps = self._drift_rng.normal(0.0, size, (samples, m))
            if first:
                steps[0] = 0.0
            walk = self._walk + np.cumsum(steps, axis=0)
            self._walk = walk[-1].copy()
            noise = noise + walk
        return noise

    def measure(self) -> np.ndarray:
        return self._state.value

    def update(self, lam: np.ndarray, contact: SensedContact | None = None) -> None:
        self._steps += 1
        if (self._steps - 1) % self.period:
            return
        sample = lam + self._bias + self._errors(1, lam.shape[0], self._steps == 1)[0]
        self._take(sample, self.resolution)

    def _take(self, sample: np.ndarray, resolution: float) -> None:
        """Take a sample into a new value array (the one :meth:`measure` gave stays as read)."""
        state = self._state
        self._state = SensorState(state.value.copy(), state.buffer, state.samples)
        sensor_sample(self._state, self.alpha, sample, resolution)

    def compiled_sensor(self, n: int, m: int) -> tuple[Any, ...] | None:
        if type(self) is not SampledForceSensor:
            return None
        return self._sampling(n, m)

    def _sampling(self, n: int, axes: int) -> SampledSensorRecord:
        """The record of the sampling for a run of n steps, of ``axes`` values a sample."""
        noise = self._errors(n // self.period + 1, axes, True)
        return SampledSensorRecord(
            self.alpha, self.period, self._bias, noise, self.resolution, self._state
        )

    def describe(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "noise": self.noise,
            "filter_time_constant": self.filter_time_constant,
            "seed": self.seed,
            "period_steps": self.period,
            "latency_samples": self.latency,
            "bias": self.bias.tolist(),
            "drift": self.drift,
            "resolution": self.resolution,
        }


class WristForceSensor(SampledForceSensor):
    r"""A force sensor at the flange (the constrained frame) carrying a tool of mass m_t, its
    centre of mass c in the sensor's frame, sampled as :class:`SampledForceSensor`.

    Sample j, of step k − 1, is the force the tool exerts on the sensor in its frame, with the
    sensor's bias b, drift w_j and noise n_j per axis and its resolution Q:

    .. math:: y_j = Q\big(R^\top (F_c + m_t (g - a_c)) + b + w_j + n_j\big)

    (:func:`wrist_reading`), a_c the centre of mass's acceleration over the step,
    (ċ_k − ċ_{k−1})/dt. With ``compensate`` the library zeroes the sensor first: at the start
    pose q_0, at rest and in free space, it averages :data:`ZEROING_SAMPLES` readings,
    o = mean(y) − R_0ᵀ m_t g, and takes every sample to :math:`F = R (y_j - o) - m_t g`
    in the world; without it o = 0 and the weight stays in. λ is then F projected on the normals
    (:func:`contact_multipliers`), and the latency, filter and hold act on it as on a contact
    sensor's. What the compensation leaves (:meth:`uncompensated`, in the run's metadata): the
    inertia m_t a_c, the drift, the zeroing's noise σ/√Z and half a resolution step.

    Args:
        robot: the arm the sensor is on (the plant's true arm, which carries the tool).
        frame: the sensor's frame, the constrained frame.
        start: the start pose q_0, where the sensor is zeroed (nq,).
        tool_mass: m_t [kg] (> 0).
        tool_com: c in the sensor's frame (3,) [m].
        compensate: zero the sensor and take the tool's weight out.
        noise, filter_time_constant, seed, period, latency, bias, drift, resolution: as
            :class:`SampledForceSensor`'s, per sensor axis; ``bias`` is one number for the
            three axes or three.
    """

    kind = "wrist"
    bias_items = "one per sensor axis"

    def __init__(
        self,
        robot: Any,
        frame: str,
        start: np.ndarray,
        tool_mass: float,
        tool_com: Any = (0.0, 0.0, 0.0),
        *,
        compensate: bool = True,
        **sampling: Any,
    ) -> None:
        super().__init__(**sampling)
        if not (np.isfinite(tool_mass) and tool_mass > 0):
            raise InvalidParameterError(f"tool_mass must be > 0 [kg]; got {tool_mass}")
        com = np.asarray(tool_com, dtype=float)
        if com.shape != (3,) or not np.isfinite(com).all():
            raise InvalidParameterError(f"tool_com must be 3 finite numbers [m]; got {tool_com!r}")
        self.robot, self.frame = robot, frame
        robot.frame_id(frame)
        self.start = robot.check_configuration(start)
        self.tool_mass, self.tool_com, self.compensate = float(tool_mass), com, bool(compensate)
        self.gravity = np.asarray(robot.gravity, dtype=float)
        self.offset = np.zeros(3)
        self._dt = 0.0

    def reset(self, m: int, dt: float) -> None:
        super().reset(3, dt)
        self._state = _sensor_state(m, self.latency)
        self._dt = dt
        self.offset = self._zeroing_offset() if self.compensate else np.zeros(3)

    def _zeroing_offset(self) -> np.ndarray:
        """o = mean of the readings at rest in free space at q_0, less R_0ᵀ m_t g (3,) [N]."""
        rotation = self.robot.frame_placement(self.start, self.frame)[:3, :3]
        weight = rotation.T @ (self.tool_mass * self.gravity)
        noise = np.random.default_rng([self.seed, 2]).normal(0.0, self.noise, (ZEROING_SAMPLES, 3))
        readings = weight + self._bias + noise
        if self.resolution > 0:
            readings = self.resolution * np.round(readings / self.resolution)
        return np.asarray(readings.mean(axis=0) - weight)

    def _motion(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """R (3, 3) and ċ (3,) [m/s] at (q, v), from Pinocchio's frame functions."""
        rotation = self.robot.frame_placement(q, self.frame)[:3, :3]
        jacobian = self.robot.frame_jacobian(q, self.frame, self.tool_com)
        return rotation, jacobian @ v

    @property
    def _compensated_mass(self) -> float:
        return self.tool_mass if self.compensate else 0.0

    def update(self, lam: np.ndarray, contact: SensedContact | None = None) -> None:
        if contact is None:
            raise InvalidParameterError(
                "a wrist sensor reads the tool's force and motion: update(lam, contact) needs "
                "the SensedContact of the step"
            )
        self._steps += 1
        if (self._steps - 1) % self.period:
            return
        rotation, before = self._motion(contact.q, contact.v)
        after = self._motion(contact.q_next, contact.v_next)[1]
        reading = wrist_reading(
            np.asarray(contact.force, dtype=float),
            rotation,
            (after - before) / self._dt,
            self.tool_mass,
            self.gravity,
        )
        reading = reading + self._bias + self._errors(1, 3, self._steps == 1)[0]
        if self.resolution > 0:
            reading = self.resolution * np.round(reading / self.resolution)
        sample = contact_multipliers(
            reading, rotation, self.offset, self._compensated_mass, self.gravity,
            np.ascontiguousarray(contact.normals, dtype=float),
        )  # fmt: skip
        self._take(sample, 0.0)

    def compiled_sensor(self, n: int, m: int) -> tuple[Any, ...] | None:
        if type(self) is not WristForceSensor:
            return None
        rotation, velocity = self._motion(self.start, np.zeros(self.robot.nv))
        return WristSensorRecord(
            self._sampling(n, 3), self.tool_mass, self.tool_com.copy(), self.gravity.copy(),
            self.offset.copy(), self._compensated_mass, rotation, velocity,
        )  # fmt: skip

    def uncompensated(self) -> dict[str, float | str]:
        """What the compensation leaves in a reading, per axis: the zeroing's noise σ/√Z [N],
        the drift's σ_w [N/√s] (σ_w √t after t seconds), half a resolution step [N], and the
        tool's inertia m_t a_c, which depends on the motion; without compensation, also the
        tool's weight m_t ‖g‖ [N] and the bias [N]."""
        left: dict[str, float | str] = {
            "zeroing_noise_N": self.noise / np.sqrt(ZEROING_SAMPLES),
            "drift_N_per_sqrt_s": self.drift,
            "resolution_N": self.resolution / 2,
            "inertia": f"{self.tool_mass:g} kg × the tool's acceleration",
        }
        if not self.compensate:
            left["weight_N"] = self.tool_mass * float(np.linalg.norm(self.gravity))
            left["bias_N"] = float(np.max(np.abs(self._bias)))
        return left

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "kind": self.kind,
            "frame": self.frame,
            "tool_mass": self.tool_mass,
            "tool_com": self.tool_com.tolist(),
            "compensation": "gravity" if self.compensate else "none",
            "zeroing_offset": self.offset.tolist(),
            "zeroing_samples": ZEROING_SAMPLES,
            "uncompensated": self.uncompensated(),
        }
