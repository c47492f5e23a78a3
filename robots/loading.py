"""Load an arm from a shipped model, an example-robot-data name, or a URDF file."""

from __future__ import annotations

import json
import logging
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from robots.end_effector import TIP_SUFFIX, add_tip_frame, choose_end_effector, tip_point
from robots.exceptions import (
    FrameNotFound,
    InvalidRobotParameter,
    JointNotFound,
    MalformedURDF,
    RobotModelNotFound,
    UnsupportedJoint,
    URDFNotFound,
)
from robots.robot import Robot
from robots.urdf import URDFInfo, build_model, read_urdf, resolve_mesh

__all__ = ["ModelEntry", "available_models", "left_out_models", "load", "resolve_model"]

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
    "so101": "gripper_frame_link",  # (so100.urdf has no such frame: it takes the default)
}

# example-robot-data names whose URDF file name does not contain the name, and why the file is
# still the one the name means (every other name must be found in its file or package name).
_ERD_ALIASES = {"solo8": "solo.urdf is the 8-joint Solo; its file name carries no number"}


@dataclass(frozen=True)
class ModelEntry:
    """One loadable model: where its URDF is and what the loader knows of it."""

    name: str
    """Name accepted by :func:`load`."""
    source: str
    """``"shipped"`` (a folder of this package), ``"example-robot-data"`` or ``"file"``."""
    urdf: Path
    """Path of the URDF file."""
    package_dirs: tuple[Path, ...]
    """Folders in which ``package://`` mesh URIs are resolved."""
    ee_frame: str | None
    """Default end-effector frame; None: chosen on loading, the tip of the chain moved by the
    most joints (see :mod:`robots.end_effector`)."""
    gravity: tuple[float, float, float] | None
    """Gravity of the model [m/s²], None for Pinocchio's default (0, 0, −9.81)."""
    description: str = ""
    floating_base: bool = False
    """example-robot-data gives the model a free-flyer root joint; :func:`load` fixes its root
    link to the world instead (hybridctl controls fixed-base arms)."""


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


def _tokens(text: str) -> set[str]:
    """Lower-case words of a name, plurals made singular (``hands`` → ``hand``)."""
    words = (word for word in re.split(r"[^a-z0-9]+", text.lower()) if word)
    return {word[:-1] if len(word) > 3 and word.endswith("s") else word for word in words}


def names_file(name: str, urdf: Path) -> bool:
    """Whether every word of a model name is in the URDF's file name or its package's name."""
    return _tokens(name) <= _tokens(urdf.stem) | _tokens(urdf.parent.parent.name)


def _erd_models(left_out: dict[str, str] | None = None) -> dict[str, ModelEntry]:
    """example-robot-data's loaders, each resolved to the URDF its name names
    (:func:`_erd_entry`); each model left out is put into ``left_out`` with the reason, where it
    is given."""
    reasons: dict[str, str] = {} if left_out is None else left_out
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - a dependency of the package
        logger.warning("example-robot-data loaders are not importable; only shipped models load")
        return {}
    entries = {}
    for name in sorted(ROBOTS):
        entry = _erd_entry(name)
        if isinstance(entry, str):
            logger.debug("example-robot-data model '%s' left out: %s", name, entry)
            reasons[name] = entry
        else:
            entries[name] = entry
    return entries


def _erd_entry(name: str) -> ModelEntry | str:
    """example-robot-data's loader ``name`` resolved to the URDF its name names, or why it is
    left out (a sentence); the caller knows the name is one of its loaders.

    A loader whose URDF does not carry its name is redirected to ``<name>_robot.urdf`` or
    ``<name>.urdf`` beside it when such a file exists (example-robot-data maps ``ur3`` to its UR5
    loader although ``ur3_robot.urdf`` ships) and is left out otherwise (``talos_legs``, which
    example-robot-data builds in code by cutting ``talos_reduced.urdf``; ``cassie``, an SDF model).
    """
    from example_robot_data.robots_loader import ROBOTS, getModelPath

    loader = ROBOTS[name]
    filename = getattr(loader, "urdf_filename", "")
    if not filename:
        return "no URDF file (example-robot-data builds it in code or from an SDF)"
    subpath = os.path.join(loader.path, loader.urdf_subpath)
    try:
        model_path = Path(getModelPath(subpath))
    except OSError:
        return f"its package {loader.path} is not installed"
    urdf = model_path / subpath / filename
    if not names_file(name, urdf) and name not in _ERD_ALIASES:
        named = [urdf.with_name(f"{name}_robot.urdf"), urdf.with_name(f"{name}.urdf")]
        found = [path for path in named if path.is_file()]
        if not found:
            return f"example-robot-data loads it from {urdf.name}, another model"
        urdf = found[0]
    if not urdf.is_file():
        return f"its URDF {urdf.name} is missing from the installed package"
    floating = bool(getattr(loader, "free_flyer", False))
    return ModelEntry(
        name=name,
        source="example-robot-data",
        urdf=urdf,
        package_dirs=(model_path, model_path.parent.parent),
        ee_frame=_ERD_EE_FRAMES.get(name),
        gravity=None,
        description=f"example-robot-data: {loader.path}/{urdf.name}"
        + ("; floating base there, loaded here with its root link fixed" if floating else ""),
        floating_base=floating,
    )


def _details(entry: ModelEntry) -> str:
    """The end-effector choice (ties listed) and the mimic joints to lock, for a description."""
    try:
        info = read_urdf(entry.urdf)
        model = pin.buildModelFromUrdf(str(entry.urdf))
    except (MalformedURDF, RuntimeError, ValueError):
        return "; does not load"
    if model.nv == 0:
        return "; no movable joint: nothing to control"
    details = ""
    if entry.ee_frame is None:
        choice = choose_end_effector(model, info.links)
        details += f"; end effector {choice.frame} ({choice.joints} joints)"
        if len(choice.candidates) > 1:
            details += f", tied with {', '.join(choice.candidates[1:])} (pass ee_frame)"
    if info.mimics:
        details += f"; gripper (mimic) joints {', '.join(m.joint for m in info.mimics)} locked"
    return details


def available_models() -> dict[str, ModelEntry]:
    """All names :func:`load` accepts, shipped models first, then example-robot-data's.

    Each name loads the URDF it names (``ur3`` the UR3). The descriptions give, for models
    without a known tool frame, the end effector :func:`load` would choose, with the candidates
    it ties with, and the mimic joints to lock. This builds every model once (≈ 0.2 s).
    """
    entries = {**_shipped_models(), **_erd_models()}
    return {
        name: ModelEntry(**{**entry.__dict__, "description": entry.description + _details(entry)})
        for name, entry in entries.items()
    }


def left_out_models() -> dict[str, str]:
    """example-robot-data's loaders that :func:`load` does not accept by name, each with why."""
    reasons: dict[str, str] = {}
    _erd_models(reasons)
    return reasons


def _looks_like_path(text: str) -> bool:
    return text.endswith((".urdf", ".xml")) or os.sep in text or "/" in text


def resolve_model(model: Any, base_dir: str | os.PathLike[str] | None) -> Any:
    """A model given as a relative URDF path, made absolute against ``base_dir``.

    Names (``"ur5"``), absolute paths, and anything that is not a string or path are returned
    unchanged, so that a scenario loader can apply it to whatever ``[robot] model`` holds::

        spec["robot"]["model"] = robots.resolve_model(spec["robot"]["model"], toml_path.parent)
    """
    if base_dir is None or not isinstance(model, str | os.PathLike):
        return model
    text = os.fspath(model)
    if not _looks_like_path(text) or os.path.isabs(os.path.expanduser(text)):
        return model
    folder = Path(base_dir).expanduser()
    if not folder.is_dir():
        raise InvalidRobotParameter(
            f"base_dir must be an existing folder (the scenario file's); got '{base_dir}'"
        )
    return str((folder / text).resolve())


def _gravity(value: Any) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        array = np.full(0, np.nan)
    if array.shape != (3,) or not np.isfinite(array).all():
        raise InvalidRobotParameter(
            f"gravity must be 3 finite numbers, the gravity vector in the world frame [m/s²] "
            f"(e.g. [0, 0, -9.81]); got {value!r}"
        )
    return array


def _off_the_chain(model: pin.Model, frame: str, locked: Sequence[str]) -> tuple[str, ...]:
    """The moving joints of ``model`` not between its root and ``frame``, not yet in ``locked``.

    Raises:
        InvalidRobotParameter: ``frame`` is not a frame name; FrameNotFound: no such frame.
    """
    if not isinstance(frame, str):
        raise InvalidRobotParameter(
            f"chain must be a frame name (a string), the end of the limb to keep; got {frame!r}"
        )
    if not model.existFrame(frame):
        raise FrameNotFound(frame, [f.name for f in model.frames])
    parent = model.frames[model.getFrameId(frame)].parentJoint
    kept = set(model.supports[parent])
    return tuple(
        model.names[i]
        for i in range(1, model.njoints)
        if i not in kept and model.joints[i].nv > 0 and model.names[i] not in locked
    )


def _gripper_joints(model: pin.Model, info: URDFInfo, locked: Sequence[str]) -> tuple[str, ...]:
    """The joints of the URDF's mimic couplings that no other moving joint follows (a
    gripper's fingers at the end of a chain), not yet in ``locked``: they are locked by default.
    A coupling with another moving joint downstream (a linkage inside the arm) is left to
    :func:`_check_joints`, which refuses it."""
    coupled = {m.joint for m in info.mimics} | {m.leader for m in info.mimics}
    coupled = {name for name in coupled if model.existJointName(name) and name not in locked}
    if not coupled:
        return ()
    moving = {model.names[i] for i in range(1, model.njoints) if model.joints[i].nv > 0}
    for name in coupled:
        downstream = {model.names[i] for i in model.subtrees[model.getJointId(name)]}
        if downstream & moving - coupled - set(locked):
            return ()
    return tuple(sorted(coupled))


def _check_joints(model: pin.Model, info: URDFInfo, locked: Sequence[str]) -> None:
    """Refuse floating/planar joints and unlocked mimic joints, saying what to do instead."""
    for index in range(1, model.njoints):
        joint, name = model.joints[index], model.names[index]
        if joint.nv == 1 and joint.nq in (1, 2):
            continue
        kind = info.joint_types.get(name, joint.shortname())
        described = f"a {kind} joint ({joint.shortname()}, nq = {joint.nq}, nv = {joint.nv})"
        if kind == "floating":
            described += ", a floating base"
        raise UnsupportedJoint(
            name,
            described,
            "hybridctl controls fixed-base arms. Fix the base: make this joint "
            'type="fixed" in the URDF (or delete it and make its child the root link), or '
            f"lock it at its neutral value with locked_joints=['{name}']",
        )
    unlocked = [m for m in info.mimics if m.joint not in locked and model.existJointName(m.joint)]
    if unlocked:
        coupled = sorted({m.joint for m in unlocked} | {m.leader for m in unlocked})
        mimic = unlocked[0]
        raise UnsupportedJoint(
            mimic.joint,
            f"a mimic joint (q = {mimic.multiplier:g} · q['{mimic.leader}'] + {mimic.offset:g})",
            "hybridctl does not model mimic couplings (Pinocchio would move it independently). "
            f"Lock the coupled joints, locked_joints={coupled!r} (a gripper's fingers), or "
            "delete the <mimic> element to control it as a joint of its own",
        )


def _is_listed(urdf: Path) -> bool:
    """The file is in this package's models or in example-robot-data's."""
    folders = [_SHIPPED_DIR]
    try:
        from example_robot_data.robots_loader import getModelPath

        folders.append(Path(getModelPath("ur_description")))
    except (ImportError, OSError):  # pragma: no cover - a dependency of the package
        pass
    resolved = urdf.resolve()
    return any(resolved.is_relative_to(folder.resolve()) for folder in folders)


def _report_implausible(entry: ModelEntry, info: URDFInfo) -> None:
    """Log each moving link whose inertia no rigid body has (:attr:`URDFInfo.implausible`).

    Logged, not raised: the dynamics stay well defined (the link's spatial inertia is positive
    semi-definite), and such links ship in example-robot-data (its Allegro hands' finger tips
    break the triangle inequality by 11 %; Alex, Bolt and PR2 have some) and in the test suite
    (``tests/test_robots.py``'s mixed-joint arm, by 2 %).

    A listed model's (shipped, or example-robot-data's, by name or by its path as a saved run
    reloads it) are logged at INFO, the user's own file's as a warning: only the file's author
    can correct it.
    """
    if not info.implausible:
        return
    own = entry.source == "file" and not _is_listed(entry.urdf)
    level = logging.WARNING if own else logging.INFO
    for error in info.implausible:
        logger.log(level, "%s: %s (loaded as it is)", entry.name, error.reason)


_MISSING_MESH = {
    "visual": "the viewer cannot draw the arm",
    "collision": "unused by the dynamics; a '<link>_tip' frame on this link is placed without it",
}


def _report_missing_meshes(entry: ModelEntry, info: URDFInfo, package_dirs: list[str]) -> None:
    """Log, at loading, every mesh file of the URDF that is not on disk (and what it costs)."""
    for name, link in info.links.items():
        for element, filename in link.meshes:
            if resolve_mesh(filename, entry.urdf, package_dirs) is None:
                logger.warning(
                    "%s: the %s mesh '%s' of link '%s' is not on disk (looked beside %s, in its "
                    "parent folders and ROS_PACKAGE_PATH): %s",
                    entry.name,
                    element,
                    filename,
                    name,
                    entry.urdf.name,
                    _MISSING_MESH[element],
                )


def load(
    spec: str | os.PathLike[str],
    *,
    ee_frame: str | None = None,
    gravity: Sequence[float] | None = None,
    locked_joints: Sequence[str] = (),
    base_dir: str | os.PathLike[str] | None = None,
    chain: str | None = None,
) -> Robot:
    """Load a fixed-base arm as a :class:`~robots.robot.Robot`.

    Args:
        spec: a shipped model name (``"paper_2link"``), an example-robot-data name (``"ur5"``,
            ``"panda"``, ``"z1"``…; see :func:`available_models`), or the path of a URDF file.
            Meshes are resolved relative to the URDF's folder and through ``package://`` URIs
            in that folder, its parents and ``ROS_PACKAGE_PATH``.
        ee_frame: end-effector frame; defaults to the model's tool frame (``tool0`` on a UR,
            ``panda_hand_tcp`` on a Panda, ``tip`` on the paper's arm), otherwise to the tip of
            the chain moved by the most joints (:mod:`robots.end_effector`; the choice, and any
            tie, is logged). ``"<link>_tip"`` names the far end of a physical link.
        gravity: gravity vector in the world frame (3,) [m/s²]; defaults to the model's
            (−9.8 along y for the paper's arm, −9.81 along z otherwise).
        locked_joints: joints fixed at their neutral value with Pinocchio's reduced model
            (e.g. ``("panda_finger_joint1", "panda_finger_joint2")``).
        base_dir: folder against which a relative URDF path is resolved (a scenario file's
            folder); the current directory when None.
        chain: a frame of one limb of a larger robot (``"LF_FOOT"`` of a quadruped, a hand of a
            mobile manipulator): the joints between the root and that frame stay, every other
            moving joint is locked at its neutral value (the list is logged), and the frame is
            the end effector unless ``ee_frame`` names another.

    Joints: revolute, prismatic and continuous (q holds (cos θ, sin θ), see
    :meth:`Robot.coordinates`). A gripper's mimic-coupled fingers (no other moving joint after
    them) are locked at their neutral value by default, and logged. A floating or planar joint,
    and a mimic coupling inside the arm, raise :class:`~robots.exceptions.UnsupportedJoint`
    saying how to fix the model. A model that
    example-robot-data loads with a floating base is loaded with its root link fixed.

    The URDF's numbers are checked before the model is built (:func:`robots.urdf.read_urdf`):
    a negative mass or principal moment, a zero joint axis, a lower limit above the upper one, a
    negative velocity or effort limit, NaN or infinity anywhere raise. A moving link whose
    inertia no rigid body has (inertia on 0 kg, moments that break the triangle inequality), and
    a mesh file that is not on disk, are logged as warnings naming the link.

    Raises:
        URDFNotFound, MalformedURDF (UnphysicalURDF for the checks above), RobotModelNotFound,
        FrameNotFound, JointNotFound, UnsupportedJoint, InvalidRobotParameter.
    """
    if not isinstance(spec, str | os.PathLike):
        raise InvalidRobotParameter(
            f"the robot must be a model name or the path of a URDF file; got {spec!r} "
            f'({type(spec).__name__}); e.g. robots.load("ur5") or robots.load("arm.urdf")'
        )
    if ee_frame is not None and not isinstance(ee_frame, str):
        raise InvalidRobotParameter(
            f"ee_frame must be a frame name (a string) or None for the model's tool frame; got "
            f"{ee_frame!r} ({type(ee_frame).__name__})"
        )
    entry = _resolve(resolve_model(spec, base_dir))
    gravity_vector = None if gravity is None else _gravity(gravity)
    if isinstance(locked_joints, str):
        raise InvalidRobotParameter(
            f"locked_joints must be a list of joint names; got the string {locked_joints!r} "
            f"(write [{locked_joints!r}])"
        )
    info = read_urdf(entry.urdf)
    _report_implausible(entry, info)
    package_dirs = [str(d) for d in entry.package_dirs]
    package_dirs += [str(p) for p in entry.urdf.resolve().parents[:5]]
    package_dirs += [p for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    package_dirs = list(dict.fromkeys(package_dirs))  # a file's folder is also its first parent
    _report_missing_meshes(entry, info, package_dirs)
    model = build_model(entry.urdf)
    if model.nv == 0:
        raise MalformedURDF(
            str(entry.urdf),
            "the model has no movable joint"
            + (
                " (only the floating base example-robot-data gives it)"
                if entry.floating_base
                else ""
            ),
        )
    if entry.floating_base:
        logger.info(
            "%s: example-robot-data gives it a floating base; loaded with its root link fixed",
            entry.name,
        )
    full_model = model
    if chain is not None:
        limb = _off_the_chain(full_model, chain, locked_joints)
        if limb:
            logger.info(
                "%s: the chain to '%s' keeps its %d joints; locked at their neutral value: %s",
                entry.name,
                chain,
                sum(full_model.joints[i].nv for i in range(1, full_model.njoints)) - len(limb),
                ", ".join(limb),
            )
        locked_joints = (*locked_joints, *limb)
        ee_frame = chain if ee_frame is None else ee_frame
    grippers = _gripper_joints(full_model, info, locked_joints)
    if grippers:
        logger.info(
            "%s: the gripper's coupled (mimic) joints %s are locked at their neutral value "
            "(q = 0, the closed gripper); name them in locked_joints to say so yourself",
            entry.name,
            ", ".join(grippers),
        )
        locked_joints = (*locked_joints, *grippers)
    lock_ids = []
    for joint in locked_joints:
        if not full_model.existJointName(joint):
            raise JointNotFound(joint, list(full_model.names[1:]))
        lock_ids.append(full_model.getJointId(joint))
    reference = pin.neutral(full_model)
    if lock_ids:
        model = pin.buildReducedModel(full_model, lock_ids, reference)
        if model.nv == 0:
            raise InvalidRobotParameter(
                f"locked_joints locks every joint of {entry.name} ({', '.join(locked_joints)}): "
                "leave at least one joint free to move"
            )
    _check_joints(model, info, tuple(locked_joints))
    if gravity_vector is not None:
        model.gravity = pin.Motion(np.concatenate([gravity_vector, np.zeros(3)]))
    elif entry.gravity is not None:
        model.gravity = pin.Motion(np.concatenate([np.asarray(entry.gravity), np.zeros(3)]))

    def add_tip(link: str) -> str:
        point = tip_point(info.links[link], lambda uri: resolve_mesh(uri, entry.urdf, package_dirs))
        return add_tip_frame(model, link, point)

    frame = ee_frame or entry.ee_frame
    if frame is None:
        choice = choose_end_effector(model, info.links)
        frame = add_tip(choice.tip_link) if choice.tip_link is not None else choice.frame
        if len(choice.candidates) > 1:
            logger.warning(
                "%s: no single end effector: the tips %s are each moved by %d joints; taking "
                "'%s' (pass ee_frame=... to choose)",
                entry.name,
                ", ".join(choice.candidates),
                choice.joints,
                frame,
            )
        else:
            logger.info(
                "%s: end effector '%s', the tip of the chain moved by the most joints (%d)",
                entry.name,
                frame,
                choice.joints,
            )
    elif (
        not model.existFrame(frame)
        and frame.endswith(TIP_SUFFIX)
        and model.existFrame(frame[: -len(TIP_SUFFIX)])
        and frame[: -len(TIP_SUFFIX)] in info.links
    ):
        add_tip(frame[: -len(TIP_SUFFIX)])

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

    logger.debug(
        "%s: %s (%s), nq = %d, nv = %d, end effector %s",
        entry.name,
        entry.urdf,
        entry.source,
        model.nq,
        model.nv,
        frame,
    )
    return Robot(
        model,
        name=entry.name,
        ee_frame=frame,
        source=str(entry.urdf),
        visual_model_factory=visual_model_factory,
        locked_joints=tuple(locked_joints),
    )


def _resolve(spec: str | os.PathLike[str]) -> ModelEntry:
    text = os.fspath(spec)
    if _looks_like_path(text):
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
    shipped = _shipped_models()
    if text in shipped:
        return shipped[text]
    entry = _erd_entry(text) if text in _erd_names() else None
    if not isinstance(entry, ModelEntry):
        raise RobotModelNotFound(text, {**shipped, **_erd_models()})
    return entry


def _erd_names() -> frozenset[str]:
    """The names of example-robot-data's loaders (empty when it cannot be imported)."""
    try:
        from example_robot_data.robots_loader import ROBOTS
    except ImportError:  # pragma: no cover - a dependency of the package
        return frozenset()
    return frozenset(ROBOTS)
