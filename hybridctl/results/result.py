"""The simulation result: logged signals, parameters, self-checks, save and load."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, NamedTuple

import numpy as np

import robots
from constraints import (
    Constraint,
    InvalidConstraint,
    Surface,
    SurfaceConstraint,
    constraint_from_description,
    tool_point,
)
from hybridctl.results.atomic_files import replacing

__all__ = [
    "PULL_TOLERANCE",
    "DynamicsResidual",
    "LearnedCompensation",
    "SimulationResult",
    "WorldMetrics",
    "carried_onto",
]

ARRAYS = (
    "t",
    "q",
    "v",
    "tau",
    "lam",
    "lam_d",
    "q_d",
    "v_d",
    "friction",
    "disturbance",
    "phi",
    "sigma_min",
    "rank_deficient",
    "contact_force",
    "in_contact",
    "impulse",
    "learned",
    "lam_measured",
)
"""Names of the arrays in ``result.npz`` (one row per step)."""

LATER_ARRAYS = ("contact_force", "in_contact", "impulse", "learned", "lam_measured")
"""Arrays that results saved before they were logged lack: :meth:`SimulationResult.load`
reads such a result with ``contact_force``, ``impulse`` and ``lam_measured`` unknown (NaN),
the tool in contact (a bilateral constraint's) and no learned output."""


class DynamicsResidual(NamedTuple):
    """The equation of motion re-evaluated on the logged signals."""

    max_abs: float
    """max_k ‖M a_k + C v_k + G + f_k + d_k + J_Φᵀ λ_k − τ_k‖_∞ over the checked steps [N·m]."""
    relative: float
    """max_abs divided by max(1 N·m, max ‖τ‖_∞)."""
    checked_steps: int
    """Steps checked (all but the last, and but those flagged rank-deficient)."""
    skipped_rank_deficient: int
    """Steps left out because J_Φ had lost rank there (λ is not determined by the dynamics)."""

    def passes(self, tolerance: float = 1e-6) -> bool:
        """True when the relative residual is at most ``tolerance``."""
        return bool(np.isfinite(self.relative) and self.relative <= tolerance)


PULL_TOLERANCE = 1e-6
"""A bilateral surface's pull [N] below which it is rounding, not a pull (the solve's λ at a
state of zero push is ±1e-10 N)."""


class LearnedCompensation(NamedTuple):
    """What a run's FNN learned against what its model missed
    (:meth:`SimulationResult.learned_compensation`)."""

    gain: float
    """Least-squares gain of the learned reduced torque on the unmodelled one [-] (1: all)."""
    correlation: float
    """Pearson's correlation of the two [-]."""
    unmodelled_rms: float
    """RMS of the unmodelled reduced torque Δ [N·m]."""
    learned_rms: float
    """RMS of the learned reduced torque [N·m]."""
    samples: int
    """Instants compared."""
    t: np.ndarray
    """Their times (K,) [s]."""
    unmodelled: np.ndarray
    """Δ (K, k) [N·m]."""
    learned: np.ndarray
    """The learned reduced torque (K, k) [N·m]."""


class WorldMetrics(NamedTuple):
    """A run measured in the world its plant simulated (:meth:`SimulationResult.world_metrics`).

    In a run without a world the true world is the nominal one, and each figure is the one the
    idealised run always reported (λ for the force, |Φ| for the surface).
    """

    tool_error_max: float
    """max ‖Π(x(q)) − Π(x_d)‖ [m]: the tool point against the reference carried onto the true
    surfaces (:meth:`SimulationResult.tool_point_errors`)."""
    tool_error_rms: float
    """Its RMS [m]."""
    force_error_max: float
    """max |F_n − F_d| over surfaces and samples [N] (:meth:`SimulationResult.normal_push`)."""
    force_error_rms: float
    """Its RMS [N]."""
    phi_max: float
    """max |Φ(q)| on the true surfaces [m] (an orientation's rows left out)."""
    penetration: float
    """max max(0, −s φ_i) [m]: how far the tool went into a surface (≥ 0)."""
    violation: float
    """What the contact model bounds: :attr:`penetration` for a unilateral or compliant
    contact, :attr:`phi_max` for a bilateral one [m]."""
    time_out_of_contact: float
    """[s] (:meth:`SimulationResult.out_of_contact`; 0 on a bilateral contact)."""
    time_pulling: float
    """[s] (:meth:`SimulationResult.pulling`; 0 on a one-sided contact)."""
    impacts: int
    """Entries into contact after a free phase (:meth:`SimulationResult.impacts`)."""
    peak_torque_ratio: float
    """max_i max_k |τ_i| / τ_max,i [-]; NaN without torque limits
    (:meth:`SimulationResult.peak_torque_ratios`)."""
    orientation_error_max: float = float("nan")
    """max θ over the orientation parts and samples [rad] (:meth:`SimulationResult.
    orientation_errors`, on the true surfaces); NaN without orientation rows."""
    orientation_error_rms: float = float("nan")
    """Its RMS [rad]."""


@dataclass
class SimulationResult:
    """One run: arrays of shape (N, …) sampled at t_k = k dt, and the run's parameters.

    Attributes:
        t: time (N,) [s]. q, q_d: configuration and its reference (N, nq) [rad].
        v, v_d: velocity and its reference (N, nv) [rad/s]. tau: applied torque (N, nv) [N·m].
        lam, lam_d: constraint force and its reference (N, m) [N]. friction, disturbance: (N, nv)
        [N·m]. phi: Φ(q) (N, m). sigma_min: σ_min(J_b) (N,). rank_deficient: (N,) bool.
        contact_force: the force of the surfaces on the tool point, world frame, friction
        included (N, 3) [N]. in_contact: whether the surface touched the tool (N,) bool.
        impulse: the constraint impulse of each step's post-step correction (an impact) (N, m)
        [N·s] (its Λ/dt is in λ).
        learned: what the controller's FNN added at its last control instant (N, p) [N·m]
            (p = 0 for a law without one; :meth:`learned_compensation` compares it with the
            torque the controller's model misses).
        lam_measured: the force sensor's reading at each step, what the force feedback saw
            (N, m) [N] (NaN where unknown).
        metadata: robot, constraint, plant, sensor, integrator, dt, controller and gains; for
            a run written into an output folder, ``run_id``, the identity every file of the
            folder carries (:mod:`hybridctl.results.atomic_files`).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    lam_d: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    friction: np.ndarray
    disturbance: np.ndarray
    phi: np.ndarray
    sigma_min: np.ndarray
    rank_deficient: np.ndarray
    contact_force: np.ndarray
    in_contact: np.ndarray
    impulse: np.ndarray
    learned: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    lam_measured: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    metadata: dict[str, Any] = field(default_factory=dict)
    plant_constraint: Constraint | None = field(default=None, repr=False, compare=False)
    """The plant's constraint itself, where the run that made this result kept it (not saved:
    a result read back rebuilds it from ``metadata``, which a user's Python surface cannot)."""
    plant: Any = field(default=None, repr=False, compare=False)
    """The plant that was simulated (a world's true plant), where the run kept it (not saved)."""

    def __post_init__(self) -> None:
        if self.learned.shape[0] != len(self.t):  # a result made without it: no learned output
            self.learned = np.zeros((len(self.t), 0))
        if self.lam_measured.shape[0] != len(self.t):  # nor a reading: unknown
            self.lam_measured = np.full(self.lam.shape, np.nan)

    def __getstate__(self) -> dict[str, Any]:
        """What a pickle keeps (for a drawing process, :class:`~hybridctl.results.outputs.
        FigureDrawers`): what :meth:`save` writes, not the plant or its constraint, which stay
        with the process that ran them (as on reading back, they are rebuilt from
        ``metadata``)."""
        return {**self.__dict__, "plant_constraint": None, "plant": None}

    # ------------------------------------------------------------------------------- storage
    def save(self, directory: str | Path) -> Path:
        """Write ``result.npz`` (the arrays of :data:`ARRAYS`, and the metadata's ``run_id``
        where it has one) and ``metadata.json``.

        Both are written to temporary files beside them first, then renamed over their names
        (:func:`hybridctl.results.atomic_files.replacing`), ``metadata.json`` last and the old one
        removed first: a save that is interrupted leaves the previous pair, or a ``result.npz``
        without ``metadata.json`` (which :meth:`load` reports), never a truncated file nor the
        arrays of one run beside the metadata of another.
        """
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        arrays_path, metadata_path = directory / "result.npz", directory / "metadata.json"
        text = json.dumps(self.metadata, indent=2, default=str)
        arrays = {name: getattr(self, name) for name in ARRAYS}
        if self.metadata.get("run_id") is not None:  # the arrays carry it too
            arrays["run_id"] = np.array(str(self.metadata["run_id"]))
        with replacing(metadata_path) as metadata_temporary:  # renamed after the arrays
            with replacing(arrays_path) as arrays_temporary:
                with arrays_temporary.open("wb") as stream:
                    np.savez(stream, **arrays)
                metadata_temporary.write_text(text, encoding="utf-8")
                metadata_path.unlink(missing_ok=True)
        return directory

    @classmethod
    def load(cls, directory: str | Path) -> SimulationResult:
        """Read a result written by :meth:`save`, checking its two files.

        Raises:
            OutputError: the folder does not exist or is empty; ``result.npz`` or
                ``metadata.json`` is missing; ``result.npz`` is truncated or corrupt, lacks an
                array of :data:`ARRAYS` or holds arrays of different lengths; ``metadata.json``
                is truncated, not JSON or not an object; an output in the folder is of another
                run than the one ``metadata.json`` names as ``run_id``
                (:func:`hybridctl.results.outputs.check_identities`). The message names the file and
                says what is wrong with it.
        """
        import zipfile

        from hybridctl.exceptions import OutputError

        directory = Path(directory)
        if not directory.is_dir():
            what = "is a file, not a folder" if directory.exists() else "does not exist"
            raise OutputError(f"no saved run at {directory}: {what}")
        arrays_path, metadata_path = directory / "result.npz", directory / "metadata.json"
        missing = [path.name for path in (arrays_path, metadata_path) if not path.is_file()]
        if missing:
            held = sorted(path.name for path in directory.iterdir())
            contents = (
                "the folder is empty"
                if not held
                else "the folder holds " + ", ".join(held[:6]) + (" …" if len(held) > 6 else "")
            )
            raise OutputError(
                f"no saved run in {directory}: {' and '.join(missing)} missing ({contents}); "
                "a run writes both (hybridctl paper/run --out, SimulationResult.save)"
            )
        try:
            with zipfile.ZipFile(arrays_path) as archive:
                names = {name.removesuffix(".npy") for name in archive.namelist()}
            absent = [name for name in ARRAYS if name not in names and name not in LATER_ARRAYS]
            if absent:
                raise OutputError(
                    f"{arrays_path} has no array {', '.join(absent)}: it was not written by "
                    f"SimulationResult.save (it holds {', '.join(sorted(names)) or 'nothing'})"
                )
            with np.load(arrays_path, allow_pickle=False) as arrays:
                data = {name: arrays[name] for name in ARRAYS if name in names}
        except OutputError:
            raise
        except Exception as error:  # zipfile, zlib, numpy's header parser: all mean "corrupt"
            raise OutputError(
                f"{arrays_path} cannot be read, it is truncated or corrupt "
                f"({type(error).__name__}: {error})"
            ) from None
        n = data["t"].shape[0] if data["t"].ndim == 1 else -1
        if n < 1:
            raise OutputError(
                f"{arrays_path}: t must hold the sample times (N,) with N ≥ 1; "
                f"it has shape {data['t'].shape}"
            )
        uneven = [f"{name} {a.shape}" for name, a in data.items() if a.ndim < 1 or len(a) != n]
        m = data["lam"].shape[1] if data["lam"].ndim == 2 else 1
        data.setdefault("contact_force", np.full((n, 3), np.nan))
        data.setdefault("in_contact", np.ones(n, dtype=bool))
        data.setdefault("impulse", np.full((n, m), np.nan))
        data.setdefault("learned", np.zeros((n, 0)))
        data.setdefault("lam_measured", np.full((n, m), np.nan))
        if uneven:
            raise OutputError(
                f"{arrays_path}: every array must have one row per sample ({n}, as t); "
                f"not {', '.join(uneven)}"
            )
        try:
            metadata = json.loads(metadata_path.read_text(encoding="utf-8"))
        except (OSError, ValueError, RecursionError) as error:  # JSONDecodeError, UnicodeError
            raise OutputError(
                f"{metadata_path} cannot be read, it is truncated or not JSON "
                f"({type(error).__name__}: {error})"
            ) from None
        if not isinstance(metadata, dict):
            raise OutputError(
                f"{metadata_path} must hold a JSON object (the run's parameters); "
                f"it holds a {type(metadata).__name__}"
            )
        from hybridctl.results.outputs import check_identities

        check_identities(directory, metadata.get("run_id"))
        return cls(**data, metadata=metadata)

    @property
    def dt(self) -> float:
        """Step [s]."""
        return float(self.metadata["dt"])

    def __len__(self) -> int:
        return len(self.t)

    # ------------------------------------------------------------------------ rebuilding
    @property
    def had_world(self) -> bool:
        """True when the plant simulated a world (:mod:`hybridctl.world`): the metadata's
        ``robot`` and ``constraint`` are then the true arm (``plant.urdf``) and surfaces, and
        ``nominal_robot`` (and ``nominal_constraint``) the controller's model."""
        return self.metadata.get("world") is not None

    def rebuild_robot(self, arm: Literal["plant", "nominal"] = "plant") -> robots.Robot:
        """Load the robot of this run again from the metadata.

        Args:
            arm: ``"plant"``: the arm the plant simulated (metadata ``robot``: a world run's
                ``plant.urdf``); ``"nominal"``: the controller's model (metadata
                ``nominal_robot``; the same arm when the run had no world).
        """
        if arm not in ("plant", "nominal"):
            raise ValueError(f"arm must be 'plant' or 'nominal'; got {arm!r}")
        key = "nominal_robot" if arm == "nominal" and self.had_world else "robot"
        spec = self.metadata[key]
        return robots.load(
            spec["source"],
            ee_frame=spec["ee_frame"],
            gravity=spec["gravity"],
            locked_joints=spec.get("locked_joints", ()),
        )

    def rebuild_constraint(self, robot: robots.Robot | None = None) -> Constraint:
        """Rebuild the plant's constraint of this run (analytic surfaces and expressions,
        orientations and their combinations: :func:`~constraints.constraint_from_description`):
        the true surfaces of a world run, on ``robot`` (the plant's arm by default); the
        constraint itself where the run kept it (:attr:`plant_constraint`) and no robot is
        given."""
        if robot is None and self.plant_constraint is not None:
            return self.plant_constraint
        robot = self.rebuild_robot() if robot is None else robot
        return constraint_from_description(robot, self.metadata["constraint"])

    def rebuild_nominal_constraint(self, robot: robots.Robot | None = None) -> Constraint:
        """Rebuild the controller's constraint (the nominal surfaces, metadata
        ``nominal_constraint``) on ``robot`` (the nominal arm by default); the plant's
        constraint when the run had no world.

        Raises:
            KeyError: a world run whose metadata lacks ``nominal_constraint`` (written by
                :meth:`hybridctl.scenarios.Scenario.run`).
        """
        if not self.had_world:
            return self.rebuild_constraint(robot)
        description = self.metadata.get("nominal_constraint")
        if description is None:
            raise KeyError(
                "nominal_constraint: this world run's metadata does not describe the nominal "
                "surfaces (Scenario.run records them)"
            )
        robot = self.rebuild_robot("nominal") if robot is None else robot
        return constraint_from_description(robot, description)

    def constraint_rows(self) -> list[dict[str, Any]]:
        """What each column of ``lam`` and ``phi`` is (m entries, :class:`~constraints.
        constraint.ConstraintRow` as dicts: ``quantity`` ``force`` [N] or ``torque`` [N·m], the
        frame and the frame axis a torque turns about): metadata ``constraint_rows``, else
        from the rebuilt constraint."""
        rows = self.metadata.get("constraint_rows")
        if rows is None:
            rows = [row.describe() for row in self.rebuild_constraint().row_meanings()]
        return [dict(row) for row in rows]

    def torque_rows(self) -> np.ndarray:
        """The columns of ``lam`` that are torques (an orientation's rows: N·m and rad to first
        order) (int)."""
        rows = self.constraint_rows()
        return np.array([i for i, row in enumerate(rows) if row["quantity"] == "torque"], int)

    def force_columns(self) -> np.ndarray:
        """The columns of ``lam`` that are not torques (the surfaces' forces [N]) (int): read
        from metadata ``constraint_rows``; every column where the run did not record them."""
        m = self.lam.shape[1]
        if self.metadata.get("constraint_rows") is None:
            return np.arange(m)
        return np.setdiff1d(np.arange(m), self.torque_rows())

    def orientation_errors(self, t_from: float = 0.0) -> np.ndarray:
        r"""θ (K, p) [rad] of each orientation part over t ≥ t_from, from the logged Φ of its
        rows (the plant's: the true surfaces in a world):

        .. math:: θ = 2 \arctan(‖Φ_{part}‖ / 2),

        exact for both measures of :mod:`constraints.orientation` (|Φ| = 2 tan(θ/2)): for an
        axis held along a direction, the angle between them (an axis alignment's: the surface
        normal, turned by its tilt); for a whole rotation, the angle of R_dᵀR. (K, 0) without
        orientation rows.
        """
        mask = self.t >= t_from
        rows = self.constraint_rows()
        parts = sorted({row["part"] for row in rows if row["quantity"] == "torque"})
        angles = np.empty((int(np.count_nonzero(mask)), len(parts)))
        for j, part in enumerate(parts):
            columns = [i for i, row in enumerate(rows) if row["part"] == part]
            norm = np.linalg.norm(self.phi[mask][:, columns], axis=1)
            angles[:, j] = 2.0 * np.arctan(0.5 * norm)
        return angles

    # ------------------------------------------------------------------------- self-checks
    def max_constraint_violation(self, t_from: float = 0.0) -> float:
        """max |Φ(q_k)| over t ≥ t_from [units of Φ, m for a surface]."""
        mask = self.t >= t_from
        return float(np.abs(self.phi[mask]).max()) if mask.any() else 0.0

    def surface_violation(self, t_from: float = 0.0) -> float:
        """max |Φ(q_k)| over t ≥ t_from of the surfaces' rows (:meth:`force_columns`: an
        orientation's angles left out) [m]."""
        phi = self.phi[self.t >= t_from][:, self.force_columns()]
        return float(np.abs(phi).max()) if phi.size else 0.0

    def dynamics_residual(self, constraint: Constraint | None = None) -> DynamicsResidual:
        r"""Re-evaluate the equation of motion on the logged signals, with the plant's arm:

        .. math:: r_k = M(q_k) a_k + C(q_k, v_k) v_k + G(q_k) + f_k + d_k − J_x(q_k)^T F_k − τ_k

        F_k is the logged ``contact_force`` (the surfaces' force on the tool point, world
        frame, contact friction and the step's impulse included) and J_x (3, nv) the
        constrained point's Jacobian on the arm. Where F_k is unknown (NaN: a result saved
        before it was logged), and for a constraint without a point (joint space), the
        constraint force J_Φᵀ λ_k takes its place (the two agree for a rigid bilateral
        surface: F = −Σ λ_i ∇φ_i).

        The acceleration is the forward difference a_k = (v_{k+1} − v_k)/dt, which is what a
        semi-implicit Euler step applies (RK4 runs show an O(dt) residual); a decimated log
        (:meth:`decimated`) keeps the consecutive pairs this needs, and only those are checked.
        The model comes only from the metadata (a fresh robot from its URDF, and the
        constraint), not from the plant: for a world run the true arm (``plant.urdf``, metadata
        ``robot``) and surfaces (:meth:`rebuild_constraint`).

        Args:
            constraint: the constraint to use (its arm is the one evaluated: pass the nominal
                one to see the model–plant mismatch); rebuilt from the metadata when None
                (needed for user implicit surfaces, which are code).
        """
        constraint = self.rebuild_constraint() if constraint is None else constraint
        checked_steps, gap = self.model_torque_gap(constraint)
        residual = gap + (self.friction + self.disturbance)[checked_steps]
        n = len(checked_steps)
        worst = float(np.abs(residual).max()) if n else 0.0
        if not np.isfinite(worst):
            worst = float("inf")
        consecutive = np.abs(np.diff(self.t) - self.dt) <= 1e-9 * self.dt
        checked, skipped = n, int(np.count_nonzero(consecutive)) - n
        scale = max(1.0, float(np.abs(self.tau).max()))
        return DynamicsResidual(worst, worst / scale, checked, skipped)

    def model_torque_gap(
        self, constraint: Constraint, steps: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        r"""The torque the arm of ``constraint`` needs beyond what was applied, friction and
        disturbance left out, at the steps checked (those of :meth:`dynamics_residual`, or
        the checked ones among ``steps``):

        .. math:: g_k = M(q_k) a_k + C(q_k, v_k) v_k + G(q_k) − J_x(q_k)^T F_k − τ_k

        (K, nv) [N·m]. With the plant's arm, g_k = −f_k − d_k (the residual is g + f + d); with
        the controller's nominal arm, g_k is the torque its model misses: mass, gravity and
        friction errors, the disturbance, the surface's friction.

        Returns:
            The steps (K,) and g at them (K, nv).
        """
        robot = constraint.robot
        if self.q.shape[1:] != (robot.nq,) or self.v.shape[1:] != (robot.nv,):
            raise ValueError(
                f"the log has nq = {self.q.shape[1]}, nv = {self.v.shape[1]} but the model "
                f"'{robot.name}' has nq = {robot.nq}, nv = {robot.nv}"
            )
        dt = self.dt
        consecutive = np.abs(np.diff(self.t) - dt) <= 1e-9 * dt
        checked = ~self.rank_deficient[:-1] & consecutive
        if steps is not None:
            chosen = np.zeros_like(checked)
            chosen[np.asarray(steps, dtype=int)[np.asarray(steps) < len(checked)]] = True
            checked &= chosen
        checked_steps = np.flatnonzero(checked)
        accelerations = (self.v[checked_steps + 1] - self.v[checked_steps]) / dt
        inverse_dynamics = robot.inverse_dynamics_along(
            self.q[checked_steps], self.v[checked_steps], accelerations
        )
        gap = (
            inverse_dynamics
            - self.tau[checked_steps]
            + self._contact_torques(constraint, checked_steps)
        )
        return checked_steps, gap

    def learned_compensation(
        self,
        nominal: Constraint,
        t_from: float = 0.0,
        samples: int = 2000,
        sigma_at_least: float = 0.0,
    ) -> LearnedCompensation:
        r"""How much of the reduced torque the controller's model misses its FNN carried.

        Δ_k = L̂(q_k)ᵀ (τ_k + J_x(q_k)ᵀ F_k − τ_model,k): the reduced torque the arm needed
        (the logged torque and contact force: M q̈ + C q̇ + G + f + d of the true arm) beyond the
        law's model term, τ_model = the nominal arm's M̂ q̈ + Ĉ q̇ + Ĝ for a law with a model
        (metadata ``controller.model`` = ``"nominal"``, the default) and 0 for one without
        (``"none"``: the paper's laws, whose FNN carries the whole dynamics). L̂ is the nominal
        tangent basis at the logged state; y_k the logged :attr:`learned` torque, reduced
        (L̂ᵀ y for a joint-space output). Over t ≥ t_from, where the tool touches, at most
        ``samples`` instants: the least-squares gain Σ y·Δ / Σ Δ·Δ (1: the FNN carries all of
        Δ) and Pearson's correlation of the stacked components.

        Args:
            nominal: the controller's model of the constraint (its arm and tangent basis).
            t_from: start of the window [s]; samples: the most instants used.
            sigma_at_least: σ_min(J_b) below which samples are left out (near rank loss the
                held basis no longer annihilates the constraint force, which grows as 1/σ).

        Raises:
            ValueError: a run whose controller logged no learned output.
        """
        if self.learned.shape[1] == 0:
            raise ValueError("this run's controller logged no learned output (no FNN)")
        kept = (self.t >= t_from) & (self.sigma_min >= sigma_at_least)
        window = np.flatnonzero(kept[:-1] & np.asarray(self.in_contact[:-1], bool))
        if window.size > samples:
            window = window[np.linspace(0, window.size - 1, samples).astype(int)]
        k = nominal.n_independent
        if window.size == 0:
            nan, none = float("nan"), np.zeros((0, k))
            return LearnedCompensation(nan, nan, nan, nan, 0, np.zeros(0), none, none)
        steps, gap = self.model_torque_gap(nominal, window)
        needed = self.tau[steps] - self._contact_torques(nominal, steps)
        model_based = (self.metadata.get("controller") or {}).get("model", "nominal") != "none"
        model_term = needed + gap  # the nominal arm's M̂ q̈ + Ĉ q̇ + Ĝ
        missing = needed - model_term if model_based else needed
        unmodelled, learned = [], []
        for step, torque in zip(steps, missing, strict=True):
            L = nominal.nullspace(self.q[step])
            unmodelled.append(L.T @ torque)
            output = self.learned[step]
            learned.append(L.T @ output if output.shape[0] == L.shape[0] else output)
        delta, y = np.asarray(unmodelled).reshape(-1, k), np.asarray(learned).reshape(-1, k)
        if delta.size == 0:
            nan = float("nan")
            return LearnedCompensation(nan, nan, nan, nan, 0, self.t[steps], delta, y)
        gain = float(np.sum(y * delta) / np.sum(delta * delta))
        correlation = float(np.corrcoef(delta.ravel(), y.ravel())[0, 1])
        return LearnedCompensation(
            gain,
            correlation,
            float(np.sqrt(np.mean(delta**2))),
            float(np.sqrt(np.mean(y**2))),
            len(steps),
            self.t[steps],
            delta,
            y,
        )

    def _contact_torques(self, constraint: Constraint, steps: np.ndarray) -> np.ndarray:
        """−J_xᵀ F_k of the logged contact force at ``steps`` (K, nv) [N·m]; J_Φᵀ λ_k where F_k
        is not finite or the constraint has no point (:meth:`dynamics_residual`)."""
        robot = constraint.robot
        torques = np.zeros((len(steps), robot.nv))
        force = np.asarray(self.contact_force, dtype=float)[steps].reshape(len(steps), -1)
        surfaces = constraint if isinstance(constraint, SurfaceConstraint) else None
        known = np.isfinite(force).all(axis=1) & (surfaces is not None and force.shape[1] == 3)
        if surfaces is not None and known.any():
            jacobians = robot.point_jacobians_along(
                self.q[steps[known]], surfaces.frame, surfaces.offset
            )
            torques[known] = -np.einsum("kin,ki->kn", jacobians, force[known])
        unknown = steps[~known]
        if unknown.size:
            jacobians = constraint.jacobians(self.q[unknown])  # the model evaluated afresh
            torques[~known] = np.einsum("kmn,km->kn", jacobians, self.lam[unknown])
        return torques

    def decimated(self, every: int) -> SimulationResult:
        """The samples k and k + 1 of every ``every`` steps (and the last): a smaller log that
        keeps what :meth:`dynamics_residual` needs (consecutive pairs) and the run's envelope
        at ``every``·dt [s]. ``every`` = 1 returns this result."""
        every = int(every)
        if every < 1:
            raise ValueError(f"every must be an integer ≥ 1; got {every}")
        if every == 1:
            return self
        n = len(self.t)
        starts = np.arange(0, n, every)
        rows = np.unique(np.concatenate([starts, np.minimum(starts + 1, n - 1), [n - 1]]))
        arrays = {name: getattr(self, name)[rows] for name in ARRAYS}
        metadata = {**self.metadata, "log_every": every, "dt": self.dt}
        return SimulationResult(**arrays, metadata=metadata)

    # ------------------------------------------------------------------------------ metrics
    def window(self, t_from: float = 0.0, sigma_at_least: float = 0.0) -> np.ndarray:
        """Mask of the samples with t ≥ t_from and σ_min(J_b) ≥ sigma_at_least."""
        return (self.t >= t_from) & (self.sigma_min >= sigma_at_least)

    def _rows(self, indices: np.ndarray | None) -> np.ndarray:
        """The sample indices (K,) of ``indices``: every sample when None, the True ones of a
        boolean mask (:meth:`window`), else the indices given.

        Raises:
            InvalidParameterError: a mask of another length than the run's.
        """
        if indices is None:
            return np.arange(len(self.t))
        chosen = np.asarray(indices)
        if chosen.dtype == bool:
            if chosen.shape != self.t.shape:
                from hybridctl.exceptions import InvalidParameterError

                raise InvalidParameterError(
                    f"a mask of the samples must have the run's {len(self.t)} entries; got "
                    f"shape {chosen.shape}"
                )
            return np.flatnonzero(chosen)
        return chosen.astype(int)

    def joint_tracking_error(self, t_from: float = 0.0) -> np.ndarray:
        """max_k |q ⊖ q_d| per velocity coordinate over t ≥ t_from (nv,) [rad or m].

        The difference is taken on the manifold, joint by joint
        (:meth:`robots.Robot.coordinate_differences`, which equals :meth:`robots.Robot.difference`):
        a continuous joint's angle error is wrapped into (−π, π], whatever turn q and q_d are on.
        For an arm of revolute and prismatic joints (nq = nv) that is q − q_d, computed without
        loading the model; with continuous joints the model is rebuilt (:meth:`rebuild_robot`).
        NaN for a joint where the run logged no reference.
        """
        mask = self.t >= t_from
        q, q_d = self.q[mask], self.q_d[mask]
        if q.shape[1] == self.v.shape[1]:  # nq = nv: every joint is one entry of q
            return np.abs(q - q_d).max(axis=0)
        return np.abs(self.rebuild_robot().coordinate_differences(q_d, q)).max(axis=0)

    def joint_velocity_error(self, t_from: float = 0.0) -> np.ndarray:
        """max_k |v − v_d| per velocity coordinate over t ≥ t_from (nv,) [rad/s or m/s]
        (v is a tangent vector: a continuous joint has one entry, its angular velocity)."""
        mask = self.t >= t_from
        return np.abs(self.v[mask] - self.v_d[mask]).max(axis=0)

    def force_tracking_error(self, t_from: float = 0.0, sigma_at_least: float = 0.0) -> float:
        """max_k ‖λ − λ_d‖_∞ over t ≥ t_from and σ_min ≥ sigma_at_least [N], on the surfaces'
        rows (:meth:`force_columns`: an orientation's torques left out)."""
        mask = self.window(t_from, sigma_at_least)
        error = self._force_error(mask)
        return float(np.abs(error).max()) if mask.any() else 0.0

    def force_rms_error(self, t_from: float = 0.0, sigma_at_least: float = 0.0) -> float:
        """RMS of λ − λ_d over the same window and rows [N]."""
        mask = self.window(t_from, sigma_at_least)
        return float(np.sqrt(np.mean(self._force_error(mask) ** 2))) if mask.any() else 0.0

    def _force_error(self, mask: np.ndarray) -> np.ndarray:
        columns = self.force_columns()
        return (self.lam[mask] - self.lam_d[mask])[:, columns]

    # ------------------------------------------------------------ metrics in the true world
    @property
    def contact_model(self) -> str:
        """The world's contact model (metadata ``world.spec.contact.model``: ``bilateral``,
        ``unilateral``, ``compliant`` or ``groove``); ``bilateral`` for a run without a world."""
        world = self.metadata.get("world") or {}
        return str(world.get("spec", {}).get("contact", {}).get("model", "bilateral"))

    @property
    def two_sided(self) -> bool:
        """Whether the contact holds both ways (``bilateral`` or ``groove``): it never lets go,
        and it may pull."""
        return self.contact_model in ("bilateral", "groove")

    def contact_sides(self) -> np.ndarray:
        """The tool's side s_i of each surface (m,), ±1, which turns λ into a push, F = −s λ
        (:mod:`hybridctl.world.sign`).

        Read from metadata ``contact_sides`` when the run recorded it; otherwise the side on
        which the commanded force is a push, s_i = −sign λ_d,i at the last sample where
        λ_d,i ≠ 0 (+1 where λ_d,i is never given: the side ∇φ_i points to).
        """
        recorded = self.metadata.get("contact_sides")
        m = self.lam.shape[1]
        if recorded is not None:
            return np.broadcast_to(np.asarray(recorded, dtype=float), (m,)).copy()
        sides = np.ones(m)
        for i in range(m):
            given = np.flatnonzero(np.isfinite(self.lam_d[:, i]) & (self.lam_d[:, i] != 0.0))
            if given.size:
                sides[i] = -np.sign(self.lam_d[given[-1], i])
        return sides

    def commanded_push(self) -> np.ndarray:
        """F_d = −s λ_d (N, m) [N], the push of each surface on the tool that was asked for."""
        return -self.contact_sides() * self.lam_d

    def normal_push(
        self, constraint: Constraint | None = None, indices: np.ndarray | None = None
    ) -> np.ndarray:
        r"""The push of each true surface on the tool, F_n (K, s) [N] (> 0 pushes it out), s
        the surfaces of the tool point (:meth:`force_columns`: an orientation's rows left out).

        For a world run whose ``contact_force`` F was logged, its components along the
        outward normals :math:`n_i = s_i ∇φ_i/‖∇φ_i‖` of the true surfaces at the tool point:
        the coefficients of F's normal part, :math:`F_n = (N N^T)^{-1} N F` with N (m, 3) the
        normals' rows (n·F for one surface; the contact's friction, tangential, drops out).
        Otherwise −s λ, which is the same force for a bilateral rigid surface with unit ∇φ.

        Args:
            constraint: the plant's constraint (true arm and surfaces); rebuilt when None.
            indices: the samples (K,); every sample when None.
        """
        rows = self._rows(indices)
        columns = self.force_columns()
        sides = self.contact_sides()[columns]
        force = np.asarray(self.contact_force, dtype=float)[rows]
        if not self.had_world or not np.isfinite(force).all():
            return -sides * self.lam[rows][:, columns]
        constraint = self._surface_constraint(constraint)
        points = constraint.robot.points_along(self.q[rows], constraint.frame, constraint.offset)
        push = np.empty((len(rows), constraint.m))
        for row, (k, x) in enumerate(zip(rows, points, strict=True)):
            constraint.set_time(float(self.t[k]))  # surfaces that move: where they were then
            normals = np.array([s.gradient(x) for s in constraint.surfaces])
            normals *= (sides / np.linalg.norm(normals, axis=1))[:, None]
            push[row] = np.linalg.solve(normals @ normals.T, normals @ force[row])
        return push

    def normal_force_errors(
        self,
        t_from: float = 0.0,
        sigma_at_least: float = 0.0,
        constraint: Constraint | None = None,
    ) -> np.ndarray:
        """F_n − F_d over t ≥ t_from and σ_min ≥ sigma_at_least (K, s) [N]
        (:meth:`normal_push`, :meth:`commanded_push`); equal to −s (λ − λ_d) for a bilateral
        rigid run."""
        rows = np.flatnonzero(self.window(t_from, sigma_at_least))
        commanded = self.commanded_push()[rows][:, self.force_columns()]
        return self.normal_push(constraint, rows) - commanded

    def tool_point_errors(
        self,
        indices: np.ndarray | None = None,
        constraint: Constraint | None = None,
        nominal: robots.Robot | None = None,
    ) -> np.ndarray:
        r"""The tool point against its reference carried onto the true surfaces (K,) [m].

        The reference is :math:`x_d = x_{nom}(q_d)`, the constrained point of the controller's
        (nominal) arm at q_d, on the nominal surfaces; x = x(q) is the point of the plant's
        (true) arm. In a world run both are projected onto the true surfaces
        (:math:`Π`, along the normal: the nearest point of a plane, sphere or cylinder; for a
        plane moved along its normal Π(x_d) is x_d translated), and the error is the distance
        within them, ‖Π(x) − Π(x_d)‖: the normal part, the tool off or into the surface, is the
        penetration's (:meth:`world_metrics`). Without a world it is ‖x(q) − x(q_d)‖. NaN
        where q_d is not given.

        Args:
            indices: the samples (K,); every sample when None.
            constraint: the plant's constraint; rebuilt when None.
            nominal: the controller's arm (the same frame and offset); rebuilt when None
                (the plant's arm for a run without a world).
        """
        rows = self._rows(indices)
        constraint = self._surface_constraint(constraint)
        if nominal is None:
            nominal = self.rebuild_robot("nominal") if self.had_world else constraint.robot
        frame, offset = constraint.frame, constraint.offset
        known = np.isfinite(self.q_d[rows]).all(axis=1)
        steps = rows[known]
        x = constraint.robot.points_along(self.q[steps], frame, offset)
        x_d = nominal.points_along(self.q_d[steps], frame, offset)
        if self.had_world:
            for i, k in enumerate(steps):
                constraint.set_time(float(self.t[k]))  # surfaces that move: where they were then
                x[i], x_d[i] = (
                    carried_onto(constraint.surfaces, point) for point in (x[i], x_d[i])
                )
        errors = np.full(len(rows), np.nan)
        errors[known] = np.linalg.norm(x - x_d, axis=1)
        return errors

    def penetration(self, t_from: float = 0.0) -> float:
        """max over t ≥ t_from of max_i max(0, −s_i φ_i(q)) [m] (φ of the true surfaces, the
        signed distance near them): how far the tool went into a surface."""
        mask = self.t >= t_from
        if not mask.any():
            return 0.0
        columns = self.force_columns()  # the surfaces' rows: an orientation's angles left out
        depth = (-self.contact_sides() * self.phi[mask])[:, columns]
        return float(max(0.0, np.nanmax(depth))) if np.isfinite(depth).any() else 0.0

    def contact_violation(self, t_from: float = 0.0) -> float:
        """What the contact model bounds over t ≥ t_from [m]: the :meth:`penetration` of a
        unilateral or compliant contact, max |Φ| of the surfaces' rows (:meth:`force_columns`)
        of a two-sided one (bilateral, groove)."""
        if self.two_sided:
            return self.surface_violation(t_from)
        return self.penetration(t_from)

    def out_of_contact(self, t_from: float = 0.0) -> np.ndarray:
        """Mask (N,) of the samples at t ≥ t_from where the tool is off a one-sided surface
        (``in_contact`` False, a unilateral or compliant contact); all False on a two-sided
        contact, which cannot let go (:meth:`pulling` says where it pulls)."""
        late = self.t >= t_from
        if self.two_sided:
            return np.zeros_like(late)
        return late & ~np.asarray(self.in_contact, dtype=bool)

    def pulling(self, t_from: float = 0.0) -> np.ndarray:
        """Mask (N,) of the samples at t ≥ t_from where a two-sided surface (bilateral, groove)
        pulls the tool (−s λ_i < −:data:`PULL_TOLERANCE` for some i: a one-sided surface would
        have let go there); all False on a one-sided contact."""
        late = self.t >= t_from
        if not self.two_sided:
            return np.zeros_like(late)
        push = (-self.contact_sides() * self.lam)[:, self.force_columns()]
        return late & np.any(push < -PULL_TOLERANCE, axis=1)

    def time_out_of_contact(self, t_from: float = 0.0) -> float:
        """Time over t ≥ t_from during which the tool is off a one-sided surface [s]
        (:meth:`out_of_contact`, samples × dt)."""
        return float(np.count_nonzero(self.out_of_contact(t_from)) * self.dt)

    def time_pulling(self, t_from: float = 0.0) -> float:
        """Time over t ≥ t_from during which a bilateral surface pulls the tool [s]
        (:meth:`pulling`, samples × dt)."""
        return float(np.count_nonzero(self.pulling(t_from)) * self.dt)

    def impacts(self, t_from: float = 0.0) -> int:
        """Entries into contact after a free phase at t ≥ t_from (``in_contact`` going from
        False to True): a rigid unilateral contact's impacts, each with a non-zero
        ``impulse``; 0 for a bilateral run."""
        contact = np.asarray(self.in_contact, dtype=bool)
        entries = np.flatnonzero(~contact[:-1] & contact[1:]) + 1
        return int(np.count_nonzero(self.t[entries] >= t_from))

    def torque_limits(self) -> np.ndarray | None:
        """|τ_i| ≤ τ_max,i (nv,) [N·m] that the run's actuators applied (metadata
        ``actuators.torque_limit_Nm``, else ``world.torque_limit``; ∞ for an unlimited
        joint); None when the run had none."""
        actuators = self.metadata.get("actuators") or {}
        limits = actuators.get("torque_limit_Nm")
        if limits is None:
            limits = (self.metadata.get("world") or {}).get("torque_limit")
        if limits is None:
            return None
        values = np.array([np.inf if x is None else float(x) for x in np.atleast_1d(limits)])
        return np.broadcast_to(values, (self.tau.shape[1],)).copy()

    def peak_torque_ratios(self) -> np.ndarray:
        """max_k |τ_i| / τ_max,i per joint (nv,) [-] (≤ 1 where the limit held); NaN without
        limits (:meth:`torque_limits`)."""
        limits = self.torque_limits()
        if limits is None:
            return np.full(self.tau.shape[1], np.nan)
        return np.abs(self.tau).max(axis=0) / limits

    def world_metrics(
        self,
        t_from: float = 0.0,
        sigma_at_least: float = 0.0,
        *,
        constraint: Constraint | None = None,
        nominal: robots.Robot | None = None,
        tool_samples: int | None = None,
    ) -> WorldMetrics:
        """Every figure of :class:`WorldMetrics` over t ≥ t_from (the force error also leaves
        out σ_min < sigma_at_least; the peak torque is over the whole run).

        Args:
            t_from: start of the window [s].
            sigma_at_least: σ_min(J_b) below which the force error leaves samples out.
            constraint, nominal: the plant's constraint and the controller's arm (rebuilt
                from the metadata when None).
            tool_samples: at most this many instants for the tool-point error, evenly spread
                (each costs two forward kinematics); every sample when None.
        """
        constraint = self._surface_constraint(constraint)
        late = np.flatnonzero(self.t >= t_from)
        chosen = late[np.isfinite(self.q_d[late]).all(axis=1)]
        if tool_samples is not None and chosen.size > tool_samples:
            chosen = chosen[np.linspace(0, chosen.size - 1, tool_samples).astype(int)]
        tool = self.tool_point_errors(chosen, constraint, nominal)
        force = self.normal_force_errors(t_from, sigma_at_least, constraint).ravel()
        ratios = self.peak_torque_ratios()
        angles = self.orientation_errors(t_from).ravel()
        return WorldMetrics(
            _finite_max(np.abs(tool)),
            _finite_rms(tool),
            _finite_max(np.abs(force)),
            _finite_rms(force),
            self.surface_violation(t_from),
            self.penetration(t_from),
            self.contact_violation(t_from),
            self.time_out_of_contact(t_from),
            self.time_pulling(t_from),
            self.impacts(t_from),
            float(np.nanmax(ratios)) if np.isfinite(ratios).any() else float("nan"),
            _finite_max(angles),
            _finite_rms(angles),
        )

    def _surface_constraint(self, constraint: Constraint | None) -> SurfaceConstraint:
        """The surfaces of the tool point (:func:`~constraints.tool_point`) of ``constraint``,
        or of the plant's rebuilt from the metadata (what the tool-point and contact metrics
        need): the constraint itself, or a combined constraint's point."""
        chosen = self.rebuild_constraint() if constraint is None else constraint
        try:
            return tool_point(chosen)[0]
        except InvalidConstraint:
            from hybridctl.exceptions import InvalidParameterError

            raise InvalidParameterError(
                f"tool-point and contact metrics need the surfaces of a tool point; this run's "
                f"{type(chosen).__name__} holds none"
            ) from None

    def is_finite(self) -> bool:
        """True when every simulated signal is finite (references are NaN when there is none)."""
        simulated = ("t", "q", "v", "tau", "lam", "friction", "disturbance", "phi", "sigma_min")
        return all(np.isfinite(getattr(self, name)).all() for name in simulated)


def _finite_max(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else float("nan")


def _finite_rms(values: np.ndarray) -> float:
    finite = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(finite**2))) if finite.size else float("nan")


def carried_onto(
    surfaces: Sequence[Surface], x: np.ndarray, tolerance: float = 1e-12
) -> np.ndarray:
    """x carried onto the intersection of the surfaces (3,) [m] by Gauss–Newton steps
    x ← x − Gᵀ (G Gᵀ)⁻¹ φ(x), G the gradients' rows (m, 3): the nearest point for a plane (one
    step), a sphere or a cylinder (the steps stay on the normal line), near it otherwise."""
    x = np.asarray(x, dtype=float).copy()
    for _ in range(50):
        phi = np.array([s.value(x) for s in surfaces])
        if np.abs(phi).max() <= tolerance:
            break
        gradients = np.array([s.gradient(x) for s in surfaces])
        x -= gradients.T @ np.linalg.solve(gradients @ gradients.T, phi)
    return x
