"""Drawing a constrained arm into a Meshcat scene: robot, surfaces, trail, target, contact force.

Everything is drawn under the visualizer's root (``/meshcat``), in world coordinates [m]:

=================================  ==============================================================
``/meshcat/robot/visuals/<geom>``  the robot, by Pinocchio's ``MeshcatVisualizer``
``/meshcat/surfaces/<i>``          surface i of the constraint, semi-transparent
``/meshcat/trail/<k>``             piece k of the path of the constrained point (a line)
``/meshcat/desired_path``          the desired path of the constrained point, x(q_d(t)) (a line)
``/meshcat/target``                the desired constrained point x(q_d), a small sphere
``/meshcat/force/<i>/shaft|head``  the contact force of surface i, an arrow (cylinder + cone)
``/meshcat/nominal_surfaces/<i>``  a run in a world: nominal surface i, beside the true one
``/meshcat/tool/contact|free``     a run in a world: the tool point, one sphere shown at a time
                                   (on the surface, or off it)
``/meshcat/gap``                   a run in a world, off the surface: the tool to its projection
``/meshcat/axes/<j>/held|target``  orientation j: the tool's held axis and the axis it is held
                                   along, two arrows from its contact point (``shaft|head``)
=================================  ==============================================================

A :class:`~constraints.CombinedConstraint` (a pad held flat) is drawn as its parts are
(:mod:`hybridctl.viewer.parts`): its point's surfaces and contact forces as for a
:class:`~constraints.SurfaceConstraint` (the rows of λ that are theirs), and each orientation's
held and target axes.

In a run in a world (:mod:`hybridctl.world`) the scene's constraint is the plant's: the true arm
and surfaces; the nominal surfaces, which the controller believes, are drawn beside them.

The shapes come from :mod:`hybridctl.viewer.geometry`, the camera from
:mod:`hybridctl.viewer.framing`, colours and sizes from :class:`~hybridctl.viewer.style.SceneStyle`;
:meth:`ConstraintScene.legend` names what is drawn, for the overlay of
:mod:`hybridctl.viewer.overlay`.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Sequence
from typing import Any

import meshcat
import meshcat.geometry as mg
import numpy as np
from meshcat.animation import AnimationFrameVisualizer

from constraints import Constraint, MovingSurface, Surface
from hybridctl.viewer.exceptions import ViewerStateError
from hybridctl.viewer.framing import (
    CameraPose,
    WorkingArea,
    set_camera,
    unit_vector,
    view_direction,
)
from hybridctl.viewer.geometry import (
    Placement,
    arrow_placements,
    contact_forces,
    direction_arrow,
    motion_placement,
    rotation_taking,
    surface_geometry,
)
from hybridctl.viewer.meshes import WholeMeshVisualizer
from hybridctl.viewer.overlay import LegendEntry, OverlaySetup, channel_names
from hybridctl.viewer.parts import drawn_parts
from hybridctl.viewer.style import SceneStyle
from robots import Robot
from robots.exceptions import HybridControlError

__all__ = ["ConstraintScene"]

logger = logging.getLogger(__name__)

ROBOT_NODE = "robot"
ROBOT_SWATCH = 0x9E9E9E
"""The legend's colour for the robot (drawn in its URDF's colours)."""
SURFACES_NODE = "surfaces"
TRAIL_NODE = "trail"
DESIRED_PATH_NODE = "desired_path"
TARGET_NODE = "target"
FORCE_NODE = "force"
NOMINAL_SURFACES_NODE = "nominal_surfaces"
TOOL_NODE = "tool"
GAP_NODE = "gap"
AXES_NODE = "axes"
HELD_AXIS_LENGTH = 0.45
"""The held axis's arrow, as a fraction of the longest force arrow."""
TARGET_AXIS_LENGTH = 0.6
"""The target axis's arrow, likewise (longer and thinner than the held one)."""

Sink = Any
"""Where commands go: the live ``meshcat.Visualizer``, or an ``AnimationFrameVisualizer`` (a
frame of an animation being recorded); meshcat has no type annotations."""


class _RigidRecorder:
    """An animation frame that records Pinocchio's transforms without their mesh scale.

    Animations hold positions and quaternions only; the scale set when the model was loaded
    stays on the node. Normalising the rotation's columns keeps the quaternion right for
    scaled meshes.
    """

    def __init__(self, frame: AnimationFrameVisualizer) -> None:
        self._frame = frame

    def __getitem__(self, path: str) -> _RigidRecorder:
        return _RigidRecorder(self._frame[path])

    def set_transform(self, matrix: np.ndarray) -> None:
        rigid = np.array(matrix, dtype=float)
        rigid[:3, :3] /= np.linalg.norm(rigid[:3, :3], axis=0)
        self._frame.set_transform(rigid)


def _place(node: Sink, placement: Placement) -> None:
    if isinstance(node, AnimationFrameVisualizer):
        rigid = Placement(placement.position, placement.rotation, np.ones(3)).matrix()
        node.set_transform(rigid)
        node.set_property("scale", "vector3", [float(s) for s in placement.scale])
    else:
        node.set_transform(placement.matrix())


def _set_visible(node: Sink, visible: bool) -> None:
    if isinstance(node, AnimationFrameVisualizer):
        node.set_property("visible", "boolean", bool(visible))
    else:
        node.set_property("visible", bool(visible))


def _material(color: int, opacity: float = 1.0) -> mg.MeshPhongMaterial:
    if opacity < 1.0:
        return mg.MeshPhongMaterial(color=color, transparent=True, opacity=opacity)
    return mg.MeshPhongMaterial(color=color)


# ---------------------------------------------------------------------------------- scene
class ConstraintScene:
    """A robot, and optionally its constraint, drawn into a meshcat visualizer.

    Construction draws the robot (Pinocchio's ``MeshcatVisualizer``, its COLLADA meshes read by
    :mod:`hybridctl.viewer.meshes`, with the robot's visual
    model, no collision model: a hidden collision group would be a second copy of every mesh in
    a replay file). :meth:`frame` draws the surfaces, target and arrows around a working area
    and aims the camera; :meth:`set_trail` (revealed piece by piece) or :meth:`draw_trail` draws
    the path followed, :meth:`set_desired_path` the desired one; :meth:`update` moves everything
    to a state, live or into an animation frame; :meth:`legend` names what is drawn.

    Args:
        vis: the root visualizer (path ``/meshcat``), typically freshly cleared.
        target: a robot, or a constraint on a robot (a :class:`SurfaceConstraint` brings its
            surfaces, constrained point and contact forces); for a run in a world, the plant's
            (true arm and surfaces).
        style: colours and sizes.
        nominal_surfaces: for a run in a world, the nominal surfaces (the controller's), drawn
            beside the true ones; with them the scene also marks the tool point, by whether it
            touches the surface (:meth:`update`'s ``in_contact``).
    """

    def __init__(
        self,
        vis: meshcat.Visualizer,
        target: Robot | Constraint,
        style: SceneStyle | None = None,
        *,
        nominal_surfaces: Sequence[Surface] = (),
    ) -> None:
        self.vis = vis
        self.style = SceneStyle() if style is None else style
        self.constraint: Constraint | None = None if isinstance(target, Robot) else target
        self.robot: Robot = target if isinstance(target, Robot) else target.robot
        self.parts = drawn_parts(self.constraint)
        """What of the constraint is drawn (:mod:`hybridctl.viewer.parts`)."""
        self.surfaces: tuple[Surface, ...] = self.parts.surfaces
        self.nominal_surfaces: tuple[Surface, ...] = tuple(nominal_surfaces)
        self.area: WorkingArea | None = None
        self.camera: CameraPose | None = None
        """The camera :meth:`frame` set (None before)."""
        self._viz = WholeMeshVisualizer(self.robot.model, None, self.robot.visual_model)
        self._viz.initViewer(viewer=vis)
        self._viz.loadViewerModel(rootNodeName=ROBOT_NODE)
        self._trail_release: np.ndarray = np.zeros(0)
        self._trail_shown: np.ndarray | None = None
        self._trail_drawn = False
        self._path_drawn = False

    # ---------------------------------------------------------------------------- drawing
    def frame(self, area: WorkingArea) -> None:
        """Draw surfaces, target and force arrows sized for ``area``, and aim the camera at it."""
        self.area = area
        style = self.style
        self._draw_surfaces(
            SURFACES_NODE,
            self.surfaces,
            _material(style.surface_color, style.surface_opacity),
            area,
        )
        self._draw_surfaces(
            NOMINAL_SURFACES_NODE,
            self.nominal_surfaces,
            _material(style.nominal_surface_color, style.nominal_surface_opacity),
            area,
        )
        _, _, target_radius = style.sizes(area.radius)
        self.vis[TARGET_NODE].set_object(mg.Sphere(target_radius), _material(style.target_color))
        self.vis[TOOL_NODE].delete()
        self.vis[GAP_NODE].delete()
        if self.marks_contact:
            for name, color in (("contact", style.contact_color), ("free", style.free_color)):
                self.vis[f"{TOOL_NODE}/{name}"].set_object(
                    mg.Sphere(0.8 * target_radius), _material(color)
                )
            self.vis[GAP_NODE].set_object(mg.Cylinder(1.0, 1.0), _material(style.free_color))
        self.vis[FORCE_NODE].delete()
        if self.parts.point is not None:
            for index in range(len(self.parts.point.surfaces)):
                _arrow_objects(self.vis[f"{FORCE_NODE}/{index}"], style.force_color)
        self.vis[AXES_NODE].delete()
        for index in range(len(self.parts.orientations)):
            _arrow_objects(self.vis[f"{AXES_NODE}/{index}/held"], style.held_axis_color)
            _arrow_objects(self.vis[f"{AXES_NODE}/{index}/target"], style.target_axis_color)
        direction = (
            unit_vector(np.asarray(style.view_direction, dtype=float))
            if style.view_direction is not None
            else view_direction(area, self.robot.gravity, self.surfaces)
        )
        self.camera = set_camera(self.vis, area, direction)
        top, bottom = style.background
        self.vis["/Background"].set_property("top_color", [float(c) for c in top])
        self.vis["/Background"].set_property("bottom_color", [float(c) for c in bottom])

    def _draw_surfaces(
        self,
        name: str,
        surfaces: Sequence[Surface],
        material: mg.MeshPhongMaterial,
        area: WorkingArea,
    ) -> None:
        """Each surface under ``name``/i, drawn around ``area``; a moving one under
        ``name``/i/at_rest, its node ``i`` carried by its motion (:meth:`update` at a time t),
        placed here at t = 0."""
        self.vis[name].delete()
        for index, surface in enumerate(surfaces):
            drawn = surface_geometry(surface, area, self.style)
            node = self.vis[f"{name}/{index}"]
            if isinstance(surface, MovingSurface):
                _place(node, motion_placement(surface, 0.0))
                node = node["at_rest"]
            node.set_object(drawn.geometry, material)
            _place(node, drawn.placement)

    def _carry_surfaces(self, sink: Sink, t: float) -> None:
        """The moving surfaces (true and nominal) where their motions have them at t [s], and
        the constraint evaluated at t (its contact forces and the tool's contact)."""
        if self.constraint is not None:
            self.constraint.set_time(t)
        for name, surfaces in (
            (SURFACES_NODE, self.surfaces),
            (NOMINAL_SURFACES_NODE, self.nominal_surfaces),
        ):
            for index, surface in enumerate(surfaces):
                if isinstance(surface, MovingSurface):
                    _place(sink[f"{name}/{index}"], motion_placement(surface, t))

    def set_trail(self, points: np.ndarray, times: np.ndarray) -> None:
        """Draw the path of the constrained point, cut into pieces that :meth:`show_trail` reveals.

        Args:
            points: positions (P, 3) [m] along the path (non-finite rows are dropped).
            times: their times (P,) [s]; a piece is released at the time of its last point.
        """
        points, times = np.asarray(points, dtype=float), np.asarray(times, dtype=float)
        keep = np.isfinite(points).all(axis=1) & np.isfinite(times)
        points, times = points[keep], times[keep]
        self.vis[TRAIL_NODE].delete()
        self._trail_shown = None
        self._trail_drawn = len(points) >= 2
        if len(points) < 2:
            self._trail_release = np.zeros(0)
            return
        bounds = np.unique(
            np.linspace(0, len(points) - 1, self.style.trail_pieces + 1).round().astype(int)
        )
        material = mg.LineBasicMaterial(color=self.style.trail_color, linewidth=2)
        for index, (start, stop) in enumerate(itertools.pairwise(bounds)):
            piece = points[start : stop + 1].T.astype(np.float32)
            self.vis[f"{TRAIL_NODE}/{index:03d}"].set_object(
                mg.Line(mg.PointsGeometry(piece), material)
            )
        self._trail_release = times[bounds[1:]]

    def draw_trail(self, points: np.ndarray) -> None:
        """Draw the path followed so far, ``points`` (P, 3) [m], as one line, replacing any
        trail (a live view that follows a run redraws it as the run goes; non-finite rows are
        dropped)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        points = points[np.isfinite(points).all(axis=1)]
        if len(self._trail_release) or len(points) < 2:  # pieces of a replayed trail
            self.vis[TRAIL_NODE].delete()
        self._trail_release, self._trail_shown = np.zeros(0), None
        self._trail_drawn = len(points) >= 2
        if self._trail_drawn:
            self.vis[f"{TRAIL_NODE}/live"].set_object(
                mg.Line(
                    mg.PointsGeometry(points.T.astype(np.float32)),
                    mg.LineBasicMaterial(color=self.style.trail_color, linewidth=2),
                )
            )

    def set_desired_path(self, points: np.ndarray) -> None:
        """Draw the desired path of the constrained point, ``points`` (P, 3) [m] in time order,
        whole, as one line (non-finite rows, where no desired configuration is known, are
        dropped; fewer than two points: no path)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        points = points[np.isfinite(points).all(axis=1)]
        self.vis[DESIRED_PATH_NODE].delete()
        self._path_drawn = len(points) >= 2
        if self._path_drawn:
            self.vis[DESIRED_PATH_NODE].set_object(
                mg.Line(
                    mg.PointsGeometry(points.T.astype(np.float32)),
                    mg.LineBasicMaterial(color=self.style.path_color, linewidth=2),
                )
            )

    def points_through(self, configurations: np.ndarray) -> np.ndarray:
        """The constrained point x(q) (P, 3) [m] of configurations (P, nq) [rad]; NaN rows for
        non-finite configurations."""
        return np.array(
            [
                self.point(q) if np.isfinite(q).all() else np.full(3, np.nan)
                for q in np.atleast_2d(np.asarray(configurations, dtype=float))
            ]
        ).reshape(-1, 3)

    def set_trail_through(self, configurations: np.ndarray, times: np.ndarray) -> None:
        """:meth:`set_trail` through the constrained point x(q) of configurations (P, nq) [rad]."""
        self.set_trail(self.points_through(configurations), times)

    def restart_trail(self) -> None:
        """Forget which trail pieces are shown: the next :meth:`show_trail` sets them all."""
        self._trail_shown = None

    def show_trail(self, time: float, sink: AnimationFrameVisualizer | None = None) -> None:
        """Show the trail pieces the arm has passed by ``time`` [s], hide the others.

        Only the pieces whose visibility changes since the last call are sent (all of them after
        :meth:`set_trail` or :meth:`restart_trail`), live or into the animation frame ``sink``.
        """
        target: Sink = self.vis if sink is None else sink
        shown = self._trail_release <= time + 1e-9
        changed = (
            np.ones(len(shown), dtype=bool)
            if self._trail_shown is None
            else shown != self._trail_shown
        )
        for index in np.flatnonzero(changed):
            _set_visible(target[f"{TRAIL_NODE}/{index:03d}"], bool(shown[index]))
        self._trail_shown = shown

    # ---------------------------------------------------------------------------- legend
    def legend(self) -> tuple[LegendEntry, ...]:
        """What the scene draws, each with its colour: the robot, the surfaces (true and
        nominal in a world run), the desired path and the target on it (when a desired path
        is drawn), the followed trail (when drawn), the contact-force arrow and the tool
        marks."""
        style = self.style
        world = bool(self.nominal_surfaces)
        entries = [LegendEntry("robot", ROBOT_SWATCH, "fill")]
        if self.surfaces:
            kinds = ", ".join(dict.fromkeys(_kind(s) for s in self.surfaces))
            label = f"{'true ' if world else ''}surface ({kinds})"
            entries.append(LegendEntry(label, style.surface_color, "fill"))
        if world:
            entries.append(
                LegendEntry(
                    "nominal surface (the controller's)", style.nominal_surface_color, "fill"
                )
            )
        if self._path_drawn:
            entries.append(LegendEntry("desired path x(q_d(t))", style.path_color, "line"))
        if self._trail_drawn:
            entries.append(LegendEntry("followed trail x(q(t))", style.trail_color, "line"))
        if self._path_drawn:
            entries.append(LegendEntry("target x(q_d) now", style.target_color, "dot"))
        if self.parts.point is not None:
            entries.append(LegendEntry("contact force −λ∇φ", style.force_color, "arrow"))
        if self.parts.orientations:
            entries.append(LegendEntry("tool's held axis", style.held_axis_color, "arrow"))
            entries.append(LegendEntry("target axis", style.target_axis_color, "arrow"))
        if self.marks_contact:
            entries.append(LegendEntry("tool on the surface", style.contact_color, "dot"))
            entries.append(LegendEntry("tool off the surface", style.free_color, "dot"))
        return tuple(entries)

    def overlay_setup(self, scale: float) -> OverlaySetup:
        """The overlay's legend (:meth:`legend`), the name of each constraint's force and the
        force [N] that fills its bar."""
        point = self.parts.point
        if point is not None and point is self.constraint:
            names = channel_names([_kind(surface) for surface in point.surfaces])
        elif self.constraint is not None:
            surfaces = () if point is None else point.surfaces
            kinds = {
                int(row): _kind(surface)
                for row, surface in zip(self.parts.point_rows, surfaces, strict=True)
            }
            meanings = self.constraint.row_meanings()
            names = tuple(
                f"λ{i + 1} ({kinds[i]})" if i in kinds else _row_name(i, meanings[i])
                for i in range(self.constraint.m)
            )
        else:
            names = ()
        return OverlaySetup(self.legend(), names, float(scale))

    # ---------------------------------------------------------------------------- updates
    @property
    def marks_contact(self) -> bool:
        """True when the scene marks the tool point by contact (a run in a world: nominal
        surfaces were given, beside a surface constraint)."""
        return bool(self.nominal_surfaces) and self.parts.point is not None

    def point(self, q: np.ndarray) -> np.ndarray:
        """The constrained point x(q) (3,) [m]; the end effector when there is no surface."""
        if self.parts.point is not None:
            return self.parts.point.point(q)
        return self.robot.frame_position(q)

    def update(
        self,
        q: np.ndarray,
        lam: np.ndarray | None = None,
        q_d: np.ndarray | None = None,
        sink: AnimationFrameVisualizer | None = None,
        in_contact: bool = True,
        t: float | None = None,
    ) -> None:
        """Move the robot to q, the target to x(q_d), and the force arrows to f = −λ ∇φ; at a
        time t, surfaces that move to where they are then.

        Args:
            q: configuration (nq,) [rad]; a non-finite q is skipped (logged at debug level).
            lam: constraint force (m,) [N]; arrows are hidden when None or non-finite.
            q_d: desired configuration (nq,) [rad]; the target is hidden when None or NaN.
            sink: an ``AnimationFrameVisualizer`` to record into; the live visualizer if None.
            in_contact: whether the surface touches the tool (:attr:`marks_contact` scenes:
                the tool marker takes the contact or the free colour, and off the surface a
                segment joins the tool to its projection on the nearest true surface).
            t: the run's time [s], where the surfaces move (None: they stay where they are).

        Raises:
            ViewerStateError: :meth:`frame` was not called first (arrows need a size).
        """
        if self.area is None:
            raise ViewerStateError("call frame(area) before update(): the scene has no size yet")
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,) or not np.isfinite(q).all():
            logger.debug("skipping a non-finite or misshapen configuration %s", q)
            return
        target_sink: Sink = self.vis if sink is None else sink
        if t is not None:
            self._carry_surfaces(target_sink, float(t))
        if sink is not None:
            self._viz.viewer = _RigidRecorder(sink)
            try:
                self._viz.display(q)
            finally:
                self._viz.viewer = self.vis
        else:
            self._viz.display(q)
        target = target_sink[TARGET_NODE]
        if q_d is not None and np.shape(q_d) == (self.robot.nq,) and np.isfinite(q_d).all():
            _place(
                target, Placement(self.point(np.asarray(q_d, dtype=float)), np.eye(3), np.ones(3))
            )
            _set_visible(target, True)
        else:
            _set_visible(target, False)
        point = self.parts.point
        if point is not None:
            m = 0 if self.constraint is None else self.constraint.m
            lam_vector = (
                np.full(m, np.nan) if lam is None else np.asarray(lam, dtype=float).reshape(-1)
            )
            if lam_vector.shape != (m,):
                lam_vector = np.full(m, np.nan)
            lam_point = lam_vector[self.parts.point_rows]
            for index, contact in enumerate(
                contact_forces(point, q, np.nan_to_num(lam_point, nan=0.0))
            ):
                shaft, head = arrow_placements(contact, self.style, self.area)
                _place(target_sink[f"{FORCE_NODE}/{index}/shaft"], shaft)
                _place(target_sink[f"{FORCE_NODE}/{index}/head"], head)
            if self.marks_contact:
                self._mark_contact(target_sink, point.point(q), bool(in_contact))
        self._place_axes(target_sink, q)

    def _place_axes(self, sink: Sink, q: np.ndarray) -> None:
        """Each orientation's held and target axes at q, arrows from its contact point
        (:data:`HELD_AXIS_LENGTH`, :data:`TARGET_AXIS_LENGTH` of the longest force arrow)."""
        if not self.parts.orientations or self.area is None:
            return
        longest, radius, _ = self.style.sizes(self.area.radius)
        for index, part in enumerate(self.parts.orientations):
            try:
                held = part.held_direction(q)
            except HybridControlError as error:  # at the measure's singularity: not drawn
                logger.debug("orientation %d not drawn at this q: %s", index, error)
                continue
            for name, direction, fraction, width in (
                ("held", held.held, HELD_AXIS_LENGTH, 1.0),
                ("target", held.target, TARGET_AXIS_LENGTH, 0.55),
            ):
                shaft, head = direction_arrow(
                    held.point, fraction * longest * direction, width * radius
                )
                _place(sink[f"{AXES_NODE}/{index}/{name}/shaft"], shaft)
                _place(sink[f"{AXES_NODE}/{index}/{name}/head"], head)

    def _mark_contact(self, sink: Sink, x: np.ndarray, in_contact: bool) -> None:
        """The tool marker at x, in its contact or free colour, and the gap segment from x to
        its projection on the nearest surface (hidden in contact)."""
        from hybridctl.results.result import carried_onto

        here = Placement(x, np.eye(3), np.ones(3))
        for name, shown in (("contact", in_contact), ("free", not in_contact)):
            node = sink[f"{TOOL_NODE}/{name}"]
            _place(node, here)
            _set_visible(node, shown)
        gap = sink[GAP_NODE]
        feet = [carried_onto((surface,), x) for surface in self.surfaces]
        foot = min(feet, key=lambda point: float(np.linalg.norm(point - x)))
        length = float(np.linalg.norm(foot - x))
        if in_contact or length < 1e-9 or self.area is None:
            _place(gap, Placement(x, np.eye(3), np.full(3, 1e-6)))
            _set_visible(gap, False)
            return
        _, radius, _ = self.style.sizes(self.area.radius)
        rotation = rotation_taking(np.array([0.0, 1.0, 0.0]), (foot - x) / length)
        scale = np.array([0.5 * radius, length, 0.5 * radius])
        _place(gap, Placement(0.5 * (x + foot), rotation, scale))
        _set_visible(gap, True)


def _arrow_objects(node: Sink, color: int) -> None:
    """A unit shaft (cylinder) and head (cone) under ``node``, placed by :meth:`update`."""
    node["shaft"].set_object(mg.Cylinder(1.0, 1.0), _material(color))
    node["head"].set_object(mg.Cylinder(1.0, radiusTop=0.0, radiusBottom=1.0), _material(color))


def _row_name(index: int, row: Any) -> str:
    """A row's overlay name: ``λ3 (τ about tool0 -y, N·m)`` for a torque."""
    if row.quantity == "torque":
        return f"λ{index + 1} ({row.label.replace('torque', 'τ')}, N·m)"
    return f"λ{index + 1} ({row.label})"


def _kind(surface: Surface) -> str:
    """A surface's kind as its description names it ("plane"), or its class's name."""
    try:
        kind = surface.describe().get("kind")
    except (AttributeError, TypeError, ValueError):
        kind = None
    return str(kind) if kind else type(surface).__name__.lower()
