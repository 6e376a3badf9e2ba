"""From a validated recipe to the robot, the reference path and the experiment."""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .. import packages
from ..equilibrium import static_equilibrium
from ..exceptions import RecipeError, TrepPinError
from ..experiment import Experiment, Limits, SensorNoise, gain_matrix
from ..limits import LimitGuard
from ..mount import mount as mount_robot
from ..paths import Arc, Hold, Line, OrientationHold, Slerp, TaskPath, rotation_from_rpy
from ..resolvers import Gains
from ..robot import Robot
from ..servo import EndStops, Servo
from ..simulation import Simulator
from ..task import Task
from ..urdf import check_moving_inertia
from ..validity import ValidityCriteria
from .document import Recipe
from .metrics_section import build_metrics
from .resolver_section import build_resolver, check_first_command
from .robot_section import mount_of
from .values import show, to_numbers


def _arm_values(value, robot: Robot, src: str, key: str, scale: float) -> np.ndarray:
    if isinstance(value, dict):
        unknown = [j for j in value if j not in robot.arm_joints]
        if unknown:
            raise RecipeError(
                src,
                key,
                f"unknown joint {show(unknown[0])}; arm joints are {list(robot.arm_joints)}",
            )
        missing = [j for j in robot.arm_joints if j not in value]
        if missing:
            raise RecipeError(src, key, f"missing arm joints {missing}")
        value = [value[j] for j in robot.arm_joints]
    a = to_numbers(value, src, key)
    if a.shape != (robot.n,):
        raise RecipeError(
            src,
            key,
            f"expected a list of {robot.n} numbers for arm joints {list(robot.arm_joints)}, "
            f"got {show(value)}",
        )
    return a * scale


def build_robot(recipe: Recipe) -> Robot:
    """The robot a recipe names (URDF path relative to the recipe file).

    With ``robot.mount`` the URDF is the arm alone: it is put on the
    compliant base the section describes (:func:`trep_pin.mount.mount`), and
    the robot's ``source`` is the composed URDF (in the cache folder).
    Without it, the URDF has its compliant joints already, named in
    ``robot.base.joints``.  Every joint must move some mass (a run needs a
    positive definite inertia matrix).
    """
    d, src = recipe.data, recipe.source
    rb = d["robot"]
    if packages.is_package_uri(rb["urdf"]):
        try:
            urdf = packages.resolve(rb["urdf"], "URDF")
        except TrepPinError as exc:
            raise RecipeError(src, "robot.urdf", str(exc)) from None
    else:
        if not str(rb["urdf"]).strip():
            raise RecipeError(src, "robot.urdf", "empty; expected the path of a URDF file")
        urdf = Path(rb["urdf"])
        if not urdf.is_absolute():
            urdf = recipe.base_dir / urdf
    if urdf.is_dir():
        raise RecipeError(src, "robot.urdf", f"{urdf} is a folder; expected a URDF file")
    if not urdf.is_file():
        raise RecipeError(src, "robot.urdf", f"URDF file {urdf} not found")
    base = rb["base"]
    try:
        task = Task(rb["task"]["frame"], tuple(rb["task"]["axes"]))
        locked = rb["locked_joints"]
        limits = {j: tuple(v) for j, v in (rb["joint_limits"] or {}).items()}
        mount = mount_of(recipe)
        if mount is not None:
            robot = mount_robot(
                urdf, mount, task, rb["masses"], locked_joints=locked, joint_limits=limits
            )
        else:
            robot = Robot.from_urdf(
                urdf, base["joints"], task, base["stiffness"], base["damping"], rb["masses"],
                locked, joint_limits=limits,
            )  # fmt: skip
        check_moving_inertia(robot.model, urdf)  # a run needs the dynamics
        return robot
    except RecipeError:
        raise
    except TrepPinError as exc:  # its field is relative to the robot section
        key = f"robot.{exc.field}" if exc.field else "robot"
        raise RecipeError(src, key, str(exc)) from None


def build_path(recipe: Recipe, start: np.ndarray, rotation: np.ndarray | None = None):
    r"""The reference path.

    Args:
        recipe: A validated recipe.
        start: Initial task coordinates of the end tip (``Robot.tip_position``).
        rotation: Initial world rotation of the task frame
            (``Robot.tip_rotation``); needed when the task has orientation
            axes.

    For a task with orientation axes, the ``arc``, ``line`` or ``hold``
    section describes the position part (over the task's position axes, in
    their order) and ``path.orientation`` the orientation: ``hold`` (the
    default) keeps the start rotation, ``interpolate`` rotates to
    ``end_rpy_deg`` (world roll, pitch, yaw) about one fixed axis
    (:class:`~trep_pin.paths.Slerp`).
    """
    d, src = recipe.data, recipe.source
    p = d["path"]
    axes = d["robot"]["task"]["axes"]
    task = Task(d["robot"]["task"]["frame"], tuple(axes))
    oriented = bool(task.orientation_axes)
    pos_axes = list(task.position_axes)
    if oriented:
        start = np.asarray(start, dtype=float)[task.position_index]
    m = start.shape[0]

    def point(key, default=None):
        if p[key] is None:
            return default
        return to_numbers(p[key], src, f"path.{key}", m)

    try:
        if not oriented:
            return _position_path(p, start, point, axes, src)
        position = _position_path(p, start, point, pos_axes, src) if pos_axes else None
        if rotation is None:
            raise RecipeError(src, "path.orientation", "the start rotation of the tip is missing")
        o = p["orientation"] or {"type": "hold"}
        if o["type"] == "hold":
            orientation = OrientationHold(rotation, float(p["duration"]))
        else:
            end = rotation_from_rpy(np.radians(to_numbers(o["end_rpy_deg"], src, "", 3)))
            _check_controlled(rotation, end, task, src)
            duration = float(o.get("duration", p["duration"]))
            orientation = Slerp(rotation, end, duration, o.get("timing", "smooth"))
        return TaskPath(task, position, orientation)
    except RecipeError:
        raise
    except TrepPinError as exc:
        raise RecipeError(src, "path", str(exc)) from None


def _check_controlled(start: np.ndarray, end: np.ndarray, task: Task, src: str) -> None:
    """Refuse an end rotation about a world axis the task does not control: the task's
    error drops it, and the run went on as if it had been asked for nothing."""
    import pinocchio as pin

    turn = pin.log3(end @ start.T)  # world axes, as the task's error
    for i, axis in enumerate(("rx", "ry", "rz")):
        if axis not in task.orientation_axes and abs(turn[i]) > 1e-6:
            raise RecipeError(
                src,
                "path.orientation.end_rpy_deg",
                f"turns the tip {math.degrees(turn[i]):.3g} deg about the world's "
                f"{axis[1]} axis from its start, which robot.task.axes "
                f"{list(task.axes)} does not control (its error would be dropped): "
                f"expected a turn about {', '.join(task.orientation_axes)} only",
            )


def _position_path(p: dict, start: np.ndarray, point, axes: list[str], src: str):
    """The ``arc``, ``line`` or ``hold`` path over the position coordinates ``axes``."""
    if p["type"] == "arc":
        kw = dict(
            sweep=math.radians(p["sweep_deg"]),
            direction=p["direction"],
            duration=float(p["duration"]),
            timing=p["timing"] or "linear",
        )
        if p["plane"] is not None:
            plane = tuple(p["plane"])
            names = all(isinstance(a, str) for a in plane)
            if not names or len(set(plane)) != 2 or len(plane) != 2 or not set(plane) <= set(axes):
                raise RecipeError(
                    src,
                    "path.plane",
                    f"expected two distinct position axes of the task among {axes}, "
                    f"got {show(p['plane'])}",
                )
            kw["plane"] = tuple(axes.index(a) for a in plane)
        a0 = math.radians(p["start_angle_deg"])
        if p["centre"] is None:
            return Arc.through(start, float(p["radius"]), a0, **kw)
        return Arc(point("centre"), float(p["radius"]), a0, **kw)
    if p["type"] == "line":
        return Line(
            point("start", start), point("end"), float(p["duration"]), p["timing"] or "smooth"
        )
    return Hold(point("position", start), float(p["duration"]))


def _gain(value, size: int, src: str, key: str, what: str) -> np.ndarray:
    """:func:`~trep_pin.experiment.gain_matrix` of the recipe's ``key``, refused naming it."""
    to_numbers(value, src, key)  # numbers, or refused as a recipe refuses them
    try:
        return gain_matrix(value, size, what)
    except TrepPinError as exc:
        raise RecipeError(src, key, str(exc)) from None


class _Start(NamedTuple):
    """The initial state a recipe gives (:func:`_initial_state`)."""

    q0: np.ndarray  # arm joints [rad or m]
    q_key: str  # the key it was given at: initial.q_deg or initial.q
    xi0: np.ndarray | None  # base coordinates, None for the static equilibrium
    xi_rate0: np.ndarray | None  # base velocity, None for zero
    xi_eq: np.ndarray  # the static equilibrium under gravity at q0


def _initial_state(recipe: Recipe, robot: Robot) -> _Start:
    """The ``initial`` section for ``robot``: the arm, the base and its equilibrium."""
    ini, src = recipe.data["initial"], recipe.source
    if ini["q_deg"] is not None:
        prismatic = [j for j in robot.arm_joints if robot.is_prismatic(j)]
        if prismatic:  # a length in degrees: read as radians it was a start 57x off
            raise RecipeError(
                src,
                "initial.q_deg",
                f"arm joint{'s' if len(prismatic) > 1 else ''} {prismatic} "
                f"{'are' if len(prismatic) > 1 else 'is'} prismatic (a length, not an angle): "
                "give the start as initial.q [rad for revolute joints, m for prismatic ones]",
            )
        q0 = _arm_values(ini["q_deg"], robot, src, "initial.q_deg", math.pi / 180.0)
    elif ini["q"] is not None:
        q0 = _arm_values(ini["q"], robot, src, "initial.q", 1.0)
    else:
        raise RecipeError(src, "initial.q_deg", "missing; expected the initial arm configuration")
    q_key = "initial.q_deg" if ini["q_deg"] is not None else "initial.q"
    xi0 = None if ini["xi"] is None else to_numbers(ini["xi"], src, "initial.xi", robot.k)
    rate = ini["xi_rate"]
    xi_rate0 = None if rate is None else to_numbers(rate, src, "initial.xi_rate", robot.k)
    try:  # the static equilibrium under gravity at q0: the start, unless initial.xi
        xi_eq = static_equilibrium(robot, q0).xi
    except TrepPinError as exc:
        raise RecipeError(src, "initial", str(exc)) from None
    offset = ini["xi_offset"]
    if xi0 is None and offset is not None:
        xi0 = xi_eq + to_numbers(offset, src, "initial.xi_offset", robot.k)
    return _Start(q0, q_key, xi0, xi_rate0, xi_eq)


def _limit_guard(recipe: Recipe) -> LimitGuard | None:
    """The joint-limit guard of ``resolver.joint_limits``, or None when it is false."""
    guard = recipe.data["resolver"]["joint_limits"]  # true, false or {horizon, velocity_scale}
    if guard is False:
        return None
    # Experiment binds it to the robot's limits
    return LimitGuard(None, **(guard if isinstance(guard, dict) else {}))


def _simulator(recipe: Recipe, robot: Robot) -> Simulator:
    """The simulator of the ``simulation`` section: period, sub-steps, servo, end stops."""
    s = recipe.data["simulation"]
    sv = s["servo"]
    return Simulator(
        robot,
        float(s["control_period"]),
        s["substeps"] if s["substeps"] == "auto" else int(s["substeps"]),
        s["integrator"],
        Servo(float(sv["bandwidth"]), float(sv["damping_ratio"]), bool(sv["saturate_torque"])),
        end_stops=EndStops(
            float(s["end_stops"]["bandwidth"]), float(s["end_stops"]["damping_ratio"])
        ),
    )


def _limits(recipe: Recipe, robot: Robot) -> Limits:
    """``simulation.limits``; the deflection limit defaults to the base's smallest range."""
    s = recipe.data["simulation"]
    max_defl = s["limits"]["max_deflection"]
    if max_defl is None:
        span = np.minimum(np.abs(robot.xi_min), np.abs(robot.xi_max))
        finite = span[np.isfinite(span) & (span > 0)]
        max_defl = float(finite.min()) if finite.size else 0.1
    return Limits(float(max_defl), float(s["limits"]["max_velocity_factor"]))


def build_experiment(recipe: Recipe, import_code: bool = True) -> Experiment:
    """Everything a run needs, from a validated recipe.

    Args:
        recipe: The recipe.
        import_code: Load a resolver of user code (``file.py:Class``, or a
            module outside trep_pin), which runs that code.  Without it
            (``trep-pin check``) such a resolver is checked by reading the
            file (:func:`~trep_pin.resolvers.inspect_resolver`) and the
            experiment holds a stand-in that cannot solve, and the
            recipe's ``metrics`` are read (:func:`.metrics_section.check_metrics`),
            not loaded.
    """
    d, src = recipe.data, recipe.source
    robot = build_robot(recipe)
    q0, q_key, xi0, xi_rate0, xi_eq = _initial_state(recipe, robot)
    xi_start = xi_eq if xi0 is None else xi0
    start = robot.tip_position(xi_start, q0)
    path = build_path(recipe, start, robot.tip_rotation(xi_start, q0))
    g = d["gains"]
    K = _gain(g["K"], robot.m, src, "gains.K", "feedback gain K [1/s]")
    G_b = _gain(g["g_b"], robot.k, src, "gains.g_b", "vibration suppression gain g_b [N s/m]")
    resolver = build_resolver(recipe, robot, Gains(K, G_b), import_code)
    guard = _limit_guard(recipe)
    sim = _simulator(recipe, robot)
    limits = _limits(recipe, robot)
    metrics = build_metrics(recipe) if import_code else ()
    s = d["simulation"]
    try:
        exp = Experiment(
            robot, path, resolver, K, G_b, q0, float(s["duration"]), sim,
            xi0=xi0, xi_rate0=xi_rate0, limits=limits, name=recipe.name, xi_eq=xi_eq,
            start_tolerance=float(s["start_tolerance"]),
            sensor_noise=SensorNoise(float(s["sensor_noise"]["deflection"]),
                                     int(s["sensor_noise"]["seed"])),
            equilibrium=s["equilibrium"],
            limit_guard=guard,
            metrics=metrics,
            validity=ValidityCriteria(**{k: float(v) for k, v in d["validity"].items()
                                         if k != "convergence"}),
        )  # fmt: skip
    except TrepPinError as exc:
        key = exc.field or "initial"
        if key == "initial.q_deg":
            key = q_key
        if key == "initial.xi" and d["initial"]["xi"] is None:  # from the offset or ξ_eq(q0)
            key = "initial" if d["initial"]["xi_offset"] is None else "initial.xi_offset"
        raise RecipeError(src, key, str(exc)) from None
    check_first_command(recipe, exp)
    return exp
