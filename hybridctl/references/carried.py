r"""A path drawn on a moving surface, carried with it: x_d(t) = T(t) y_d(t).

The path y_d(t) is given in the surface's own coordinates (a function of t, or a pattern of
:mod:`~hybridctl.references.patterns` on a chart of the surface at rest, :attr:`MovingSurface.
surface <constraints.moving_surface.MovingSurface.surface>`), and the motion T(t) = (R, p) of
the surface carries it into the world: x_d(t) = R(t) y_d(t) + p(t). Each sample is then put on
the surface where it is at t and turned into joint space as a fixed surface's path is
(:class:`~hybridctl.references.task_space.TaskSpaceReference`: inverse kinematics, projection
onto Φ(q, t) = 0, cubic splines). The splines' q̇_d then holds the surface's motion, J_Φ q̇_d +
∂Φ/∂t ≈ 0, to their interpolation error (O(h³) for a velocity, h the sample spacing).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from constraints import MovingSurfaceConstraint
from constraints.motion import Motion
from hybridctl.exceptions import InvalidParameterError
from hybridctl.references.patterns import SurfacePath
from hybridctl.references.task_space import TaskSpaceReference

__all__ = ["CarriedPathReference"]


class CarriedPathReference(TaskSpaceReference):
    """A task-space reference on a moving surface, its path carried by the surface's motion.

    Args:
        constraint: a :class:`~constraints.MovingSurfaceConstraint`.
        path: y_d(t) (3,) [m] in the surface's own coordinates: a function of t or a pattern.
        force, t_end, posture, sample_dt, end_margin, posture_gain, force_ramp: see
            :class:`~hybridctl.references.task_space.TaskSpaceReference`.
        motion: the motion that carries the path; the constraint's first moving surface's when
            None.

    Raises:
        InvalidParameterError: a constraint that does not move.
    """

    def __init__(
        self,
        constraint: MovingSurfaceConstraint,
        path: Callable[[float], np.ndarray] | SurfacePath,
        force: Any,
        *,
        motion: Motion | None = None,
        **options: Any,
    ) -> None:
        if not isinstance(constraint, MovingSurfaceConstraint):
            raise InvalidParameterError(
                "CarriedPathReference carries a path on a moving surface: give a "
                f"MovingSurfaceConstraint (a fixed surface's path: TaskSpaceReference); got "
                f"{type(constraint).__name__}"
            )
        self.motion = constraint.moving_surfaces[0].motion if motion is None else motion
        self.body_path = path
        if options.get("t_end") is None and isinstance(path, SurfacePath):
            options["t_end"] = path.duration
        super().__init__(constraint, self._carried, force, **options)
        constraint.set_time(0.0)

    def _carried(self, t: float) -> np.ndarray:
        """x_d(t) = R(t) y_d(t) + p(t) (3,) [m]."""
        return self.motion.state(t).carry(np.asarray(self.body_path(t), dtype=float))

    def _on_surface(self, x: np.ndarray) -> np.ndarray:
        """x itself: the sample is put on the surface at its own time, in :meth:`_solve_ik`."""
        return x

    def _solve_ik(
        self, q: np.ndarray, target: np.ndarray, posture: np.ndarray, gain: float, t: float
    ) -> np.ndarray:
        """The fixed surface's solve with the surface where it is at t."""
        self.constraint.set_time(t)
        target = super()._on_surface(target)
        return super()._solve_ik(q, target, posture, gain, t)

    def describe(self) -> dict[str, Any]:
        description = {**super().describe(), "kind": "carried", "motion": self.motion.describe()}
        if isinstance(self.body_path, SurfacePath):
            description["path"] = self.body_path.describe()
        return description
