"""How a viewer scene looks: colours and sizes, validated once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hybridctl.exceptions import InvalidParameterError

__all__ = ["SceneStyle"]


def _check_positive(value: float | None, what: str, *, allow_none: bool = True) -> None:
    if value is None and allow_none:
        return
    if value is None or not np.isfinite(value) or value <= 0.0:
        raise InvalidParameterError(
            f"SceneStyle.{what} must be a finite positive number; got {value!r}"
        )


@dataclass(frozen=True)
class SceneStyle:
    """How the scene looks. Lengths left at None scale with the working area's radius R.

    Attributes:
        force_scale: force per metre of arrow k_f [N/m].
        force_max_length: longest arrow [m]; None: 0.6 R.
        arrow_radius: radius of the arrow's shaft [m]; None: 0.012 R.
        target_radius: radius of the desired-point sphere [m]; None: 0.03 R.
        plane_size: side of the square patch drawn for a plane [m]; None: 2 R.
        plane_thickness: thickness of that patch [m], laid on the side away from the robot.
        cylinder_length: length of the piece drawn of an infinite cylinder [m]; None: 2 R.
        implicit_resolution: grid cells along the longest side of an implicit surface's box.
        trail_pieces: pieces the trail is cut into (each appears once the arm has passed it).
        surface_color, surface_opacity: colour (0xRRGGBB) and opacity in (0, 1] of surfaces.
        trail_color, target_color, force_color: colours (0xRRGGBB).
        path_color: colour of the desired path x(q_d(t)) over the run (0xRRGGBB).
        nominal_surface_color, nominal_surface_opacity: the nominal surfaces of a run in a
            world, drawn beside the true ones.
        contact_color, free_color: the tool marker of a run in a world, touching the surface
            and off it (with a line of ``free_color`` to its projection on the surface).
        held_axis_color, target_axis_color: an orientation's arrows, the tool's held axis and
            the axis it is held along (the target's arrow is longer and thinner, so that both
            show where they coincide).
        view_direction: direction from the working area's centre to the camera (3,); None:
            chosen by :func:`view_direction`.
        background: RGB colours in [0, 1] at the top and bottom of the background gradient
            (meshcat's default blue would be mistaken for the arm's blue links in screenshots).
    """

    force_scale: float = 25.0
    force_max_length: float | None = None
    arrow_radius: float | None = None
    target_radius: float | None = None
    plane_size: float | None = None
    plane_thickness: float = 0.005
    cylinder_length: float | None = None
    implicit_resolution: int = 28
    trail_pieces: int = 60
    surface_color: int = 0x607D8B
    surface_opacity: float = 0.35
    trail_color: int = 0xC2185B
    target_color: int = 0x2E7D32
    force_color: int = 0xE53935
    path_color: int = 0x43A047
    nominal_surface_color: int = 0xFFB300
    nominal_surface_opacity: float = 0.18
    contact_color: int = 0x2E7D32
    free_color: int = 0xFF6F00
    held_axis_color: int = 0x1E88E5
    target_axis_color: int = 0xFDD835
    view_direction: tuple[float, float, float] | None = None
    background: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.98, 0.98, 0.98),
        (0.80, 0.81, 0.84),
    )

    def sizes(self, radius: float) -> tuple[float, float, float]:
        """Longest arrow, arrow shaft radius and target radius [m] for a working area radius [m]."""
        max_length = self.force_max_length if self.force_max_length is not None else 0.6 * radius
        shaft = self.arrow_radius if self.arrow_radius is not None else 0.012 * radius
        target = self.target_radius if self.target_radius is not None else 0.03 * radius
        return max_length, shaft, target

    def __post_init__(self) -> None:
        _check_positive(self.force_scale, "force_scale", allow_none=False)
        _check_positive(self.plane_thickness, "plane_thickness", allow_none=False)
        for name in (
            "force_max_length",
            "arrow_radius",
            "target_radius",
            "plane_size",
            "cylinder_length",
        ):
            _check_positive(getattr(self, name), name)
        for name in ("surface_opacity", "nominal_surface_opacity"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise InvalidParameterError(
                    f"SceneStyle.{name} must be in (0, 1]; got {getattr(self, name)!r}"
                )
        for name in ("implicit_resolution", "trail_pieces"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 2:
                raise InvalidParameterError(
                    f"SceneStyle.{name} must be an integer ≥ 2; got {value!r}"
                )
        colors = np.asarray(self.background, dtype=float)
        if colors.shape != (2, 3) or not ((colors >= 0.0) & (colors <= 1.0)).all():
            raise InvalidParameterError(
                f"SceneStyle.background must be two RGB triples in [0, 1]; got {self.background!r}"
            )
        if self.view_direction is not None:
            direction = np.asarray(self.view_direction, dtype=float)
            if direction.shape != (3,) or not np.isfinite(direction).all() or not direction.any():
                raise InvalidParameterError(
                    "SceneStyle.view_direction must be 3 finite numbers, not all zero; "
                    f"got {self.view_direction!r}"
                )
