"""Load an arm from a shipped model, an example-robot-data name, or a URDF file."""

from __future__ import annotations

import json
import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from robots.exceptions import JointNotFound, MalformedURDF, RobotModelNotFound, URDFNotFound
from robots.robot import Robot

__all__ = ["ModelEntry", "available_models", "load"]

logger = logging.getLogger(__name__)

_SHIPPED_DIR = Path(__file__).resolve().parent

# End-effector frames of example-robot-data arms whose last frame is not the tool point.
_ERD_EE_FRAMES = {
    "panda": "panda_hand_tcp",
    "panda_collision": "panda_hand_tcp",
    "ur3": "tool0",
    "ur5": "tool0",
    "ur10": "tool0",
    "ur3_limited": "tool0",
    "ur5_limited": "tool0",
    "ur10_limited": "tool0",
    "z1": "gripperStator",
    "xarm7": "link_eef",
    "so100": "gripper_frame_link",
    "so101": "gripper_frame_link",
}


@dataclass(frozen=True)
class ModelEntry:
    """One loadable model: where its URDF is and what the loader knows of it."""

    name: str
    """Name accepted by :func:`load`."""
    source: str
    """``"shipped"`` (a folder of this package) or ``"example-robot-data"``."""
    urdf: Path
    """Path of the URDF file."""
    package_dirs: tuple[Path, ...]
    """Folders in which ``package://`` mesh URIs are resolved."""
    ee_frame: str | None
    """Default end-effector frame, None for the model's last body frame."""
    gravity: tuple[float, float, float] | None
    """Gravity of the model [m/s²], None for Pinocchio's default (0, 0, −9.81)."""
    description: str = ""


def _shipped_models() -> dict[str, ModelEntry]:
    entries = {}
    for manifest in sorted(_SHIPPED_DIR.glob("*/model.json")):
        spec = json.loads(manifest.read_text())
        folder = manifest.parent
        gravity = spec.get("gravity")
        entries[folder.name] = ModelEntry(
            name=folder.name,
            source="shipped",
            urdf=folder / spec["urdf"],
            package_dirs=(folder,),
            ee_frame=spec.get("ee_frame"),
            gravity=None
            if gravity is None
            else (float(gravity[0]), float(gravity[1]), float(gravity[2])),
            description=spec.get("description", ""),
        )
    return entries


def _erd_models() -> dict[str, ModelEntry]:
    try:
        from example_robot_data.robots_loader import ROBOTS, getModelPath
    except ImportError:  # pragma: no cover - a dependency of the package
        logger.warning("example-robot-data loaders are not importable; only shipped models load")
        return {}
    entries = {}
    for name, loader in sorted(ROBOTS.items()):
        subpath = os.path.join(loader.path, loader.urdf_subpath)
        try:
            model_path = Path(getModelPath(subpath))
        except OSError:
            continue
        urdf = model_path / subpath / loader.urdf_filename
        entries[name] = ModelEntry(
            name=name,
            source="example-robot-data",
            urdf=urdf,
            package_dirs=(model_path, model_path.parent.parent),
            ee_frame=_ERD_EE_FRAMES.get(name),
            gravity=None,
            description=f"example-robot-data: {loader.path}/{loader.urdf_filename}",
        )
    return entries


def available_models() -> dict[str, ModelEntry]:
    """All names :func:`load` accepts, shipped models first, then example-robot-data's."""
    return {**_shipped_models(), **_erd_models()}


def _default_ee_frame(model: pin.Model) -> str:
    """The last body frame of the model: the distal link of a serial arm."""
    bodies = [frame.name for frame in model.frames if frame.type == pin.FrameType.BODY]
    return bodies[-1] if bodies else model.frames[-1].name


def load(
    spec: str | os.PathLike[str],
    *,
    ee_frame: str | None = None,
    gravity: Sequence[float] | None = None,
    locked_joints: Sequence[str] = (),
) -> Robot:
    """Load a fixed-base arm as a :class:`~robots.robot.Robot`.

    Args:
        spec: a shipped model name (``"paper_2link"``), an example-robot-data name (``"ur5"``,
            ``"panda"``, ``"z1"``…), or the path of a URDF file. Meshes are resolved relative
            to the URDF's folder and through ``package://`` URIs in that folder, its parents
            and ``ROS_PACKAGE_PATH``.
        ee_frame: end-effector frame; defaults to the model's tool frame (``tool0`` on a UR,
            ``panda_hand_tcp`` on a Panda, ``tip`` on the paper's arm) or its last body frame.
        gravity: gravity vector in the world frame (3,) [m/s²]; defaults to the model's
            (−9.8 along y for the paper's arm, −9.81 along z otherwise).
        locked_joints: joints fixed at their neutral value with Pinocchio's reduced model
            (e.g. ``("panda_finger_joint1", "panda_finger_joint2")``).

    Raises:
        URDFNotFound, MalformedURDF, RobotModelNotFound, FrameNotFound, JointNotFound.
    """
    entry = _resolve(spec)
    try:
        model = pin.buildModelFromUrdf(str(entry.urdf))
    except (RuntimeError, ValueError) as error:
        raise MalformedURDF(str(entry.urdf), str(error).strip()) from None
    if model.nv == 0:
        raise MalformedURDF(str(entry.urdf), "the model has no movable joint")
    full_model = model
    lock_ids = []
    for joint in locked_joints:
        if not full_model.existJointName(joint):
            raise JointNotFound(joint, list(full_model.names[1:]))
        lock_ids.append(full_model.getJointId(joint))
    reference = pin.neutral(full_model)
    if lock_ids:
        model = pin.buildReducedModel(full_model, lock_ids, reference)
    if gravity is not None:
        model.gravity = pin.Motion(np.concatenate([np.asarray(gravity, float), np.zeros(3)]))
    elif entry.gravity is not None:
        model.gravity = pin.Motion(np.concatenate([np.asarray(entry.gravity), np.zeros(3)]))

    package_dirs = [str(d) for d in entry.package_dirs]
    package_dirs += [str(p) for p in entry.urdf.resolve().parents[:5]]
    package_dirs += [p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]

    def visual_model_factory() -> pin.GeometryModel:
        try:
            geometry = pin.buildGeomFromUrdf(
                full_model, str(entry.urdf), pin.GeometryType.VISUAL, package_dirs=package_dirs
            )
        except (RuntimeError, ValueError) as error:
            raise MalformedURDF(str(entry.urdf), f"visual geometry: {error}") from None
        if lock_ids:
            _, geometry = pin.buildReducedModel(full_model, geometry, lock_ids, reference)
        return geometry

    return Robot(
        model,
        name=entry.name,
        ee_frame=ee_frame or entry.ee_frame or _default_ee_frame(model),
        source=str(entry.urdf),
        visual_model_factory=visual_model_factory,
        locked_joints=tuple(locked_joints),
    )


def _resolve(spec: str | os.PathLike[str]) -> ModelEntry:
    text = os.fspath(spec)
    looks_like_path = text.endswith((".urdf", ".xml")) or os.sep in text or "/" in text
    if looks_like_path:
        path = Path(text).expanduser()
        if not path.is_file():
            raise URDFNotFound(text)
        for entry in _shipped_models().values():  # a shipped model's file keeps its settings
            if entry.urdf.resolve() == path.resolve():
                return entry
        return ModelEntry(
            name=path.stem,
            source="file",
            urdf=path.resolve(),
            package_dirs=(path.resolve().parent,),
            ee_frame=None,
            gravity=None,
        )
    models = available_models()
    if text not in models:
        raise RobotModelNotFound(text, models)
    return models[text]
