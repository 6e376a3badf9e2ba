"""The ``robot`` section's values: the compliant base, the task, joint limits, masses.

Checked before any model is loaded (the types were checked already); the
joints and frames themselves are checked when the robot is built
(:func:`~.build.build_robot`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from ..composition import BASE, MOUNT_AXES, WORLD, joint_name
from ..exceptions import RecipeError
from ..mount import Mount, MountError, from_recipe_section
from ..paths import TIMINGS
from ..task import ORIENTATION_AXES, POSITION_AXES, TASK_AXES
from .values import is_number, show, to_numbers

if TYPE_CHECKING:
    from .document import Recipe


def check_base(recipe: Recipe) -> None:
    """``robot.base`` (the URDF's compliant joints) or ``robot.mount``, not both."""
    rb, src = recipe.data["robot"], recipe.source
    if rb["mount"] is not None:
        if (recipe.raw.get("robot") or {}).get("base") is not None:
            raise RecipeError(
                src,
                "robot.base",
                "not used with robot.mount: the mount generates the compliant joints "
                f"({', '.join(joint_name(a) for a in rb['mount']['axes'] if isinstance(a, str))}) "
                "and takes their stiffness and damping from robot.mount",
            )
        mount_of(recipe)
        return
    joints = rb["base"]["joints"]
    if joints is None:
        raise RecipeError(
            src,
            "robot.base.joints",
            "missing; expected the compliant joints of the URDF, or a robot.mount section "
            "that puts the arm on a compliant base",
        )
    if not joints or not all(isinstance(j, str) for j in joints):
        raise RecipeError(
            src, "robot.base.joints", f"expected a list of joint names, got {show(joints)}"
        )


def mount_of(recipe: Recipe) -> Mount | None:
    """The recipe's compliant base (:class:`~trep_pin.mount.Mount`), or None without one."""
    section = recipe.data["robot"]["mount"]
    if section is None:
        return None
    try:
        return from_recipe_section(section)
    except MountError as exc:
        key = {"xyz": "pose.xyz", "rpy": "pose.rpy"}.get(exc.key, exc.key)
        raise RecipeError(recipe.source, f"robot.mount.{key}", str(exc)) from None


def check_task(recipe: Recipe) -> None:
    """``robot.task.axes`` and how the path fits them (``path.orientation``)."""
    d, src = recipe.data, recipe.source
    axes = d["robot"]["task"]["axes"]
    _check_axes(axes, src)
    _check_path_fits(axes, d["path"], src)
    _check_orientation(axes, d["path"], src)


def _check_axes(axes: list, src: str) -> None:
    """``robot.task.axes``: at least one, each a known axis, none given twice."""
    if not axes:
        raise RecipeError(src, "robot.task.axes", f"expected at least one of {list(TASK_AXES)}")
    for a in axes:
        if a not in TASK_AXES:
            raise RecipeError(
                src,
                "robot.task.axes",
                f"unknown axis {show(a)}; expected axes among {list(TASK_AXES)}",
            )
    if len(set(axes)) != len(axes):
        twice = next(a for a in axes if axes.count(a) > 1)
        raise RecipeError(src, "robot.task.axes", f"axis {show(twice)} given twice in {show(axes)}")


def _check_path_fits(axes: list, p: dict, src: str) -> None:
    """The path's position part against the task's position axes (x, y, z)."""
    positions = [a for a in axes if a in POSITION_AXES]
    if not positions and p["type"] != "hold":
        raise RecipeError(
            src,
            "path.type",
            f"a {show(p['type'])} path moves the position, but the task axes {axes} have no "
            "position axis (x, y, z); use a 'hold' path with path.orientation",
        )
    if p["type"] == "arc" and len(positions) < 2:
        raise RecipeError(
            src,
            "path.type",
            f"an 'arc' path lies in a plane of two position axes, but the task axes {axes} "
            f"have {len(positions)}; add one to robot.task.axes or use a 'line' path",
        )
    if not positions and p["position"] is not None:
        raise RecipeError(
            src, "path.position", f"the task axes {axes} have no position axis (x, y, z)"
        )


_ORIENTATION_KEYS = {
    "hold": {"type"},
    "interpolate": {"type", "end_rpy_deg", "timing", "duration"},
}


def _check_orientation(axes: list, p: dict, src: str) -> None:
    """``path.orientation``: for a task with orientation axes, ``hold`` or ``interpolate``."""
    o = p["orientation"]
    if o is None:
        return
    if not any(a in ORIENTATION_AXES for a in axes):
        raise RecipeError(
            src,
            "path.orientation",
            f"the task axes {axes} have no orientation axis (rx, ry, rz); add them to "
            "robot.task.axes or remove path.orientation",
        )
    kind = o.get("type")
    if not isinstance(kind, str) or kind not in _ORIENTATION_KEYS:
        raise RecipeError(
            src, "path.orientation.type", f"expected 'hold' or 'interpolate', got {show(kind)}"
        )
    for key in o:
        if key not in _ORIENTATION_KEYS[kind]:
            raise RecipeError(
                src,
                f"path.orientation.{key}",
                f"not used by a {show(kind)} orientation; expected {sorted(_ORIENTATION_KEYS[kind])}",
            )
    if kind == "interpolate":
        _check_interpolation(o, p, src)


def _check_interpolation(o: dict, p: dict, src: str) -> None:
    """An ``interpolate`` orientation: its end (roll, pitch, yaw), timing and duration."""
    if o.get("end_rpy_deg") is None:
        raise RecipeError(
            src,
            "path.orientation.end_rpy_deg",
            "missing; expected the end orientation as roll, pitch, yaw [deg] (world axes)",
        )
    to_numbers(o["end_rpy_deg"], src, "path.orientation.end_rpy_deg", 3)
    timing = o.get("timing", "smooth")
    if timing not in TIMINGS:
        raise RecipeError(
            src,
            "path.orientation.timing",
            f"expected one of {list(TIMINGS)}, got {show(timing)}",
        )
    duration = o.get("duration", p["duration"])
    if not is_number(duration) or not duration > 0:
        raise RecipeError(
            src,
            "path.orientation.duration",
            f"expected a positive time [s], got {show(duration)}",
        )


def check_joint_limits(recipe: Recipe) -> None:
    """``robot.joint_limits``: ``{joint: [lower, upper]}`` [rad or m], finite, lower < upper."""
    src = recipe.source
    for joint, value in (recipe.data["robot"]["joint_limits"] or {}).items():
        key = f"robot.joint_limits.{joint}"
        if not (isinstance(value, list) and len(value) == 2 and all(is_number(x) for x in value)):
            raise RecipeError(src, key, f"expected [lower, upper] [rad or m], got {value!r}")
        if not all(math.isfinite(x) for x in value):
            raise RecipeError(src, key, f"expected finite numbers, got {value!r}")
        if not value[0] < value[1]:
            raise RecipeError(src, key, f"expected lower < upper, got {value!r}")


def check_masses(recipe: Recipe) -> None:
    """``robot.masses``: ``{link: mass}``, each positive and finite [kg]; not a link of the
    ``mount``, whose mass is ``robot.mount.mass`` (given twice, one silently won)."""
    robot = recipe.data["robot"]
    mount_links = {WORLD, BASE} | {f"{joint_name(a)}_link" for a in MOUNT_AXES}
    for link, mass in (robot["masses"] or {}).items():
        if robot.get("mount") and link in mount_links:
            raise RecipeError(
                recipe.source,
                f"robot.masses.{link}",
                f"{link!r} is a link of the mount, whose mass and inertia robot.mount gives "
                "(mass, inertia, com); give it there, once",
            )
        if not is_number(mass) or not mass > 0 or not math.isfinite(mass):
            raise RecipeError(
                recipe.source,
                f"robot.masses.{link}",
                f"expected a positive mass [kg], got {show(mass)}",
            )
