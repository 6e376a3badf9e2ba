r"""Put any URDF arm on a compliant base: the base, and the mounted robot.

A :class:`Mount` describes the base: ``k`` = 1 to 6 compliant coordinates
:math:`\Delta\xi` (translations ``x``, ``y``, ``z`` along and rotations
``rx``, ``ry``, ``rz`` about the axes of the base frame), their stiffness
:math:`K_b` and damping :math:`D_b` (scalar, one value per coordinate or a
k x k symmetric matrix), the base's mass and inertia, and the pose of the
arm's root link on the base; :func:`from_recipe_section` reads one from a
recipe's ``robot.mount``.  :func:`~trep_pin.composition.compose` builds the
whole system as one URDF (:mod:`trep_pin.composition` describes it: a joint
``base_<axis>`` per coordinate, the base link ``base``, the fixed joint
``base_mount`` to the arm); :func:`mount` writes it to a file and loads it
as a :class:`~trep_pin.robot.Robot`, whose ``source`` is that file, so the
Rerun recording and any other URDF tool see the mounted robot.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .composition import MOUNT_AXES, compose, joint_name
from .exceptions import JointLimitError, ModelError, MountError, TrepPinError
from .linalg import symmetric_matrix
from .robot import Robot
from .task import Task
from .urdf_checks import inertia_problem

__all__ = ["Mount", "MountError", "from_recipe_section", "mount"]

#: Default joint limits :math:`\pm` [m] for translations and [rad] for rotations.
DEFAULT_MAX_DEFLECTION = {"translation": 0.1, "rotation": 0.5}


def _vector3(value, key: str) -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float) if value is not None else np.zeros(3)
    except (TypeError, ValueError):
        a = np.full(1, np.nan)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise MountError(key, f"{key}: expected 3 finite numbers, got {value!r}")
    return a


@dataclass(frozen=True, eq=False, repr=False)
class Mount:
    r"""A compliant base to put an arm on.

    Args:
        axes: The compliant coordinates, in the order of :math:`\Delta\xi`:
            distinct entries of ``x``, ``y``, ``z`` (translations [m]) and
            ``rx``, ``ry``, ``rz`` (rotations [rad]), in the base frame.
        stiffness: :math:`K_b` [N/m, N m/rad]: a scalar, one value per axis
            or a k x k symmetric positive semi-definite matrix.
        damping: :math:`D_b` [N s/m, N m s/rad], same forms.
        mass: Base mass [kg], > 0 (keyword only).
        inertia: Base rotational inertia about its centre of mass [kg m^2]:
            a scalar (isotropic), 3 diagonal values or a 3 x 3 symmetric
            positive semi-definite matrix, in the base frame.
        com: Base centre of mass in the base frame [m].
        xyz: Position of the arm's root link in the base frame [m].
        rpy: Orientation of the arm's root link (roll, pitch, yaw) [rad].
        max_deflection: Joint limits :math:`\pm` of each coordinate [m or
            rad]: a scalar or one value per axis; default 0.1 m for
            translations and 0.5 rad for rotations.
        plate: Size ``[lx, ly, lz]`` [m] of a box drawn for the base (visual
            only), centred under the base frame's origin with its top face
            at ``z = 0``, so that the recording shows the base move; default
            none.

    Raises:
        MountError: A value that is not what is expected; its ``key`` names
            the parameter.
    """

    axes: tuple[str, ...]
    stiffness: np.ndarray
    damping: np.ndarray = 0.0
    mass: float = field(kw_only=True)
    inertia: np.ndarray = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    xyz: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rpy: np.ndarray = field(default_factory=lambda: np.zeros(3))
    max_deflection: np.ndarray | None = None
    plate: np.ndarray | None = None

    def __post_init__(self):
        axes = (self.axes,) if isinstance(self.axes, str) else tuple(self.axes)
        if not 1 <= len(axes) <= len(MOUNT_AXES):
            raise MountError("axes", f"axes: expected 1 to 6 of {list(MOUNT_AXES)}, got {axes}")
        for a in axes:
            if a not in MOUNT_AXES:
                raise MountError("axes", f"axes: unknown axis {a!r}; expected {list(MOUNT_AXES)}")
        if len(set(axes)) != len(axes):
            raise MountError("axes", f"axes: repeated axis in {list(axes)}")
        k = len(axes)
        set_ = object.__setattr__
        set_(self, "axes", axes)
        for key in ("stiffness", "damping"):
            try:
                set_(self, key, symmetric_matrix(getattr(self, key), k, key))
            except (TrepPinError, TypeError, ValueError) as exc:
                raise MountError(key, str(exc)) from None
            if not np.all(np.isfinite(getattr(self, key))):
                raise MountError(key, f"{key}: expected finite numbers")
        try:
            mass = float(self.mass)
        except (TypeError, ValueError):
            raise MountError("mass", f"mass: expected a number [kg], got {self.mass!r}") from None
        if not (mass > 0.0 and math.isfinite(mass)):
            raise MountError("mass", f"mass: expected a positive mass [kg], got {self.mass!r}")
        set_(self, "mass", mass)
        try:
            inertia = symmetric_matrix(self.inertia, 3, "inertia")
        except (TrepPinError, TypeError, ValueError) as exc:
            raise MountError("inertia", str(exc)) from None
        if not np.all(np.isfinite(inertia)):
            raise MountError("inertia", "inertia: expected finite numbers")
        if problem := inertia_problem(inertia):
            raise MountError("inertia", f"inertia: {problem}; expected a body's")
        set_(self, "inertia", inertia)
        for key in ("com", "xyz", "rpy"):
            set_(self, key, _vector3(getattr(self, key), key))
        if self.max_deflection is None:
            limits = [
                DEFAULT_MAX_DEFLECTION["translation" if len(a) == 1 else "rotation"] for a in axes
            ]
        else:
            try:
                limits = np.broadcast_to(np.asarray(self.max_deflection, dtype=float), (k,))
            except (TypeError, ValueError):
                limits = np.full(k, np.nan)
            if not np.all(np.isfinite(limits) & (limits > 0.0)):
                raise MountError(
                    "max_deflection",
                    f"max_deflection: expected a positive limit [m or rad], or {k} of them, "
                    f"got {self.max_deflection!r}",
                )
        set_(self, "max_deflection", np.asarray(limits, dtype=float))
        if self.plate is not None:
            plate = _vector3(self.plate, "plate")
            if not np.all(plate > 0.0):
                raise MountError(
                    "plate", f"plate: expected 3 positive sizes [m], got {self.plate!r}"
                )
            set_(self, "plate", plate)

    @property
    def k(self) -> int:
        """Number of compliant coordinates."""
        return len(self.axes)

    def __repr__(self) -> str:
        def short(a):
            return np.round(a, 12).tolist()

        return (
            f"Mount(axes={list(self.axes)}, stiffness={short(self.stiffness)}, "
            f"damping={short(self.damping)}, mass={self.mass!r}, "
            f"inertia={short(self.inertia)}, com={short(self.com)}, xyz={short(self.xyz)}, "
            f"rpy={short(self.rpy)}, max_deflection={short(self.max_deflection)}"
            + ("" if self.plate is None else f", plate={short(self.plate)}")
            + ")"
        )

    @property
    def joint_names(self) -> tuple[str, ...]:
        r"""The compliant joints, in the order of :math:`\Delta\xi`."""
        return tuple(joint_name(a) for a in self.axes)


def mount(
    arm_urdf: str | Path,
    base: Mount,
    task: Task,
    masses: dict[str, float] | None = None,
    directory: str | Path | None = None,
    locked_joints: dict[str, float] | None = None,
    joint_limits: dict[str, tuple[float, float]] | None = None,
) -> Robot:
    """The :class:`~trep_pin.robot.Robot` of an arm on a compliant base.

    Composes the URDF (:func:`~trep_pin.composition.compose`), writes it (to
    ``directory``, default :func:`~trep_pin.composition.cache_dir`) and loads
    it; ``Robot.source`` is the written file.

    Args:
        arm_urdf: The arm alone: a file, or a ``package://`` URI.
        base: The compliant base.
        task: The controlled frame (a link or joint of the arm) and axes.
        masses: Link masses replacing the URDF's, as in
            :meth:`Robot.from_urdf <trep_pin.robot.Robot.from_urdf>`.
        directory: Where the composed URDF goes.
        locked_joints: Arm joints held fixed (``{name: value}``), as in
            :meth:`Robot.from_urdf <trep_pin.robot.Robot.from_urdf>`.
        joint_limits: Arm joints' position limits (``{name: (lower, upper)}``
            [rad or m]) replacing the URDF's, as in
            :meth:`Robot.from_urdf <trep_pin.robot.Robot.from_urdf>`.
    """
    composition = compose(arm_urdf, base)
    path = composition.write(directory)
    named = f"{arm_urdf} (mounted as {path})"
    error = None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            robot = Robot.from_urdf(
                path,
                composition.base_joints,
                task,
                base.stiffness,
                base.damping,
                masses,
                locked_joints,
                joint_limits,
            )
        except ModelError as exc:
            error = exc
    for w in caught:  # the composed file's warnings (zero limits, ...), naming the arm's file
        warnings.warn(str(w.message).replace(f"{path}: ", f"{named}: ", 1), w.category, 2)
    if isinstance(error, JointLimitError):  # the same error, naming the arm's file
        raise JointLimitError(named, error.joint, error.detail) from None
    if error is not None:  # name the arm's file first, the composed one beside it
        raise ModelError(str(error).replace(f"{path}: ", f"{named}: ", 1), field=error.field)
    return robot


def from_recipe_section(section: dict) -> Mount:
    """A :class:`Mount` from a recipe's ``robot.mount`` section (``pose: {xyz, rpy}``)."""
    pose = section.get("pose") or {}

    def given(key, default):
        value = section.get(key)
        return default if value is None else value

    return Mount(
        axes=tuple(section["axes"]),
        stiffness=section["stiffness"],
        damping=given("damping", 0.0),
        mass=section["mass"],
        inertia=given("inertia", 0.0),
        com=section.get("com"),
        xyz=pose.get("xyz"),
        rpy=pose.get("rpy"),
        max_deflection=section.get("max_deflection"),
        plate=section.get("plate"),
    )
