r"""A MuJoCo model of a trep-pin :class:`~trep_pin.robot.Robot`, from the same URDF file.

MuJoCo is an engine independent of Pinocchio (its own URDF importer, its own
composite-rigid-body, Jacobian, recursive Newton-Euler and integrators), so a
quantity both engines agree on to rounding is not an artefact of either.
:func:`mujoco_twin` loads the file trep-pin loaded (``robot.source``: the
URDF itself, or the composed URDF a mount writes) and makes of it the system
trep-pin simulates, no more:

* ``<visual>`` and ``<collision>`` elements are dropped before MuJoCo reads
  the file (only the ``<inertial>`` elements matter, and mesh files need not
  load), and the compiler takes no inertia from geoms
  (``inertiafromgeom="false"``), does not fuse the bodies of fixed joints
  (``fusestatic="false"``: the task frame stays a body, every ``<inertial>``
  stays where the URDF puts it) and does not alter inertias
  (``balanceinertia="false"``, ``boundmass = boundinertia = 0``, MuJoCo's
  defaults, checked here).
* Joints trep-pin locks (``robot.locked_joints``, a mimic included) are
  removed and their child body is moved to the locked value, as
  ``pinocchio.buildReducedModel`` holds them; MuJoCo's ``<mimic>`` equality
  goes with them.
* A moving body without mass whose only child sits at its origin (the
  massless links between the joints of a multi-axis mount, which MuJoCo
  refuses as "moving bodies must have mass") gives its joints to that child,
  before the child's own: the same chain of joint motions.
* The compliant base joints get MuJoCo's joint spring and damper
  (``jnt_stiffness``, ``dof_damping``, spring rest ``qpos_spring = 0``) from
  trep-pin's ``robot.K_b``, ``robot.D_b`` (diagonal: a MuJoCo spring acts on
  one joint), checked against the ``<compliance>`` elements of the file.
  The URDF's ``<dynamics damping friction>`` of the arm joints, which
  trep-pin does not model, are zeroed; optional arm springs and dampers
  (about ``q_spring``) stand in for a servo in trajectory checks.
* Constraints are off (joint limits: trep-pin's ABA does not enforce them;
  there is no geom to collide), gravity is ``robot.model.gravity``.

Coordinates are mapped by joint name: :attr:`MujocoTwin.qpos` and
:attr:`MujocoTwin.dof` give, for each Pinocchio configuration and velocity
coordinate, its MuJoCo index.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

import mujoco
import numpy as np

from trep_pin.robot import Robot

_IDENTITY_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class MujocoTwin:
    """A compiled MuJoCo model of a robot, with the coordinate maps.

    Attributes:
        model: The MuJoCo model.
        data: Its data (state and computed quantities).
        qpos: MuJoCo ``qpos`` index of each Pinocchio configuration coordinate.
        dof: MuJoCo dof index of each Pinocchio velocity coordinate.
        body: MuJoCo id of the body of the task frame.
    """

    model: mujoco.MjModel
    data: mujoco.MjData
    qpos: np.ndarray
    dof: np.ndarray
    body: int

    def set_state(self, x: np.ndarray, v: np.ndarray) -> None:
        """Set ``qpos``, ``qvel`` from a Pinocchio configuration and velocity."""
        self.data.qpos[self.qpos] = x
        self.data.qvel[self.dof] = v

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """The Pinocchio configuration and velocity of the current MuJoCo state."""
        return self.data.qpos[self.qpos].copy(), self.data.qvel[self.dof].copy()

    def forward(self, x: np.ndarray, v: np.ndarray) -> None:
        """Set the state and run ``mj_forward`` (kinematics, inertia, forces, ``qacc``)."""
        self.set_state(x, v)
        mujoco.mj_forward(self.model, self.data)

    def mass_matrix(self) -> np.ndarray:
        """``mj_fullM`` after :meth:`forward`, rows and columns in Pinocchio's order."""
        nv = self.model.nv
        M = np.zeros((nv, nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return M[np.ix_(self.dof, self.dof)]

    def frame_jacobian(self) -> np.ndarray:
        """``mj_jacBody`` of the task body after :meth:`forward`: ``[jacp; jacr]``, (6, nv).

        ``jacp`` maps the velocities to the velocity of the body's origin and
        ``jacr`` to its angular velocity, both in world axes: Pinocchio's
        ``LOCAL_WORLD_ALIGNED`` frame Jacobian.  Columns in Pinocchio's order.
        """
        nv = self.model.nv
        jacp, jacr = np.zeros((3, nv)), np.zeros((3, nv))
        mujoco.mj_jacBody(self.model, self.data, jacp, jacr, self.body)
        return np.vstack((jacp, jacr))[:, self.dof]


def _read_urdf(path: str) -> tuple[str, dict[str, tuple[float, float]]]:
    """The URDF text without ``<visual>`` and ``<collision>`` elements, and its
    ``<compliance stiffness damping>`` values by joint name."""
    root = ET.parse(path).getroot()
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    compliance = {
        j.get("name"): (float(c.get("stiffness")), float(c.get("damping")))
        for j in root.iter("joint")
        if (c := j.find("compliance")) is not None
    }
    return ET.tostring(root, encoding="unicode"), compliance


def _lock(spec: mujoco.MjSpec, name: str, value: float) -> None:
    r"""Remove joint ``name`` and move its body to the joint's displacement ``value``.

    A slide joint moves the body by ``value`` along its axis, a hinge turns
    it by ``value`` about its axis through its anchor, both in the body's
    frame: the body's pose in its parent becomes ``T_parent_body · T_joint(value)``.
    """
    joint = spec.joint(name)
    if abs(joint.ref) > 0.0:
        raise ValueError(f"locked joint {name!r}: expected ref = 0, got {joint.ref}")
    body = joint.parent
    axis = np.asarray(joint.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    quat = np.asarray(body.quat, dtype=float)
    quat = quat / np.linalg.norm(quat)
    shift = np.zeros(3)
    if joint.type == mujoco.mjtJoint.mjJNT_SLIDE:
        local = axis * value
    elif joint.type == mujoco.mjtJoint.mjJNT_HINGE:
        turn = np.zeros(4)
        mujoco.mju_axisAngle2Quat(turn, axis, value)
        anchor = np.asarray(joint.pos, dtype=float)
        turned = np.zeros(3)
        mujoco.mju_rotVecQuat(turned, anchor, turn)
        local = anchor - turned  # the body origin, turned about the anchor
        new_quat = np.zeros(4)
        mujoco.mju_mulQuat(new_quat, quat, turn)
        body.quat = new_quat
    else:
        raise ValueError(f"locked joint {name!r}: expected a slide or hinge joint")
    mujoco.mju_rotVecQuat(shift, local, quat)
    body.pos = np.asarray(body.pos, dtype=float) + shift
    for eq in list(spec.equalities):
        if name in (eq.name1, eq.name2):
            spec.delete(eq)
    spec.delete(joint)


_JOINT_FIELDS = ("type", "axis", "pos", "range", "limited", "ref", "springref", "armature")


def _joint_copy(joint) -> dict:
    return {"name": joint.name, **{f: getattr(joint, f) for f in _JOINT_FIELDS}}


def _add_joint(body, fields: dict) -> None:
    joint = body.add_joint(name=fields["name"])
    for f in _JOINT_FIELDS:
        value = fields[f]
        setattr(joint, f, value.copy() if isinstance(value, np.ndarray) else value)


def _fold_massless_joint_bodies(spec: mujoco.MjSpec) -> None:
    """Give the joints of each massless moving body to its one child at its origin."""
    for body in list(spec.bodies):
        if not body.joints or body.mass > 0.0:
            continue
        children = body.bodies
        if len(children) != 1 or body.geoms or body.sites:
            raise ValueError(f"massless moving body {body.name!r}: expected one child body")
        child = children[0]
        if np.any(np.asarray(child.pos) != 0.0) or not np.array_equal(child.quat, _IDENTITY_QUAT):
            raise ValueError(
                f"massless moving body {body.name!r}: expected its child {child.name!r} "
                "at its origin"
            )
        moved = [_joint_copy(j) for j in body.joints] + [_joint_copy(j) for j in child.joints]
        for j in list(body.joints) + list(child.joints):
            spec.delete(j)
        for fields in moved:
            _add_joint(child, fields)


def mujoco_twin(
    robot: Robot,
    arm_stiffness: np.ndarray | None = None,
    arm_damping: np.ndarray | None = None,
    q_spring: np.ndarray | None = None,
    locked_joints: dict[str, float] | None = None,
) -> MujocoTwin:
    r"""MuJoCo's model of ``robot``, from the URDF file ``robot.source``.

    Args:
        robot: The trep-pin robot.
        arm_stiffness: Spring constant of each arm joint [N m/rad or N/m],
            shape (n,); zero by default.
        arm_damping: Damper constant of each arm joint [N m s/rad or N s/m],
            shape (n,); zero by default.
        q_spring: Rest position of the arm springs [rad or m], shape (n,).
        locked_joints: ``{joint: value}`` held fixed; ``robot.locked_joints``
            by default.
    """
    K_b, D_b = robot.K_b, robot.D_b
    for what, M in (("K_b", K_b), ("D_b", D_b)):
        if np.any(M != np.diag(np.diag(M))):
            raise ValueError(f"{what} is not diagonal: a MuJoCo joint spring acts on one joint")
    text, compliance = _read_urdf(robot.source)
    for i, b in enumerate(robot.base_joints):
        if b in compliance and compliance[b] != (K_b[i, i], D_b[i, i]):
            raise ValueError(
                f"base joint {b!r}: <compliance> {compliance[b]} but the robot has "
                f"K_b = {K_b[i, i]}, D_b = {D_b[i, i]}"
            )

    spec = mujoco.MjSpec.from_string(text)
    spec.compiler.fusestatic = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.balanceinertia = False
    if spec.compiler.boundmass != 0.0 or spec.compiler.boundinertia != 0.0:
        raise ValueError("MuJoCo's compiler bounds masses or inertias: they would differ")
    locks = robot.locked_joints if locked_joints is None else locked_joints
    for name, value in locks.items():
        _lock(spec, name, value)
    _fold_massless_joint_bodies(spec)
    model = spec.compile()

    n = robot.n
    kp = np.zeros(n) if arm_stiffness is None else np.asarray(arm_stiffness, float)
    kd = np.zeros(n) if arm_damping is None else np.asarray(arm_damping, float)
    q_s = np.zeros(n) if q_spring is None else np.asarray(q_spring, float)
    model.dof_frictionloss[:] = 0.0
    model.dof_armature[:] = 0.0
    springs = {b: (K_b[i, i], D_b[i, i], 0.0) for i, b in enumerate(robot.base_joints)}
    springs |= {a: (kp[i], kd[i], q_s[i]) for i, a in enumerate(robot.arm_joints)}
    pm = robot.model
    qpos, dof = np.zeros(pm.nq, dtype=int), np.zeros(pm.nv, dtype=int)
    if model.njnt != pm.njoints - 1 or model.nv != pm.nv:
        raise ValueError(
            f"MuJoCo has {model.njnt} joints and {model.nv} dofs, Pinocchio "
            f"{pm.njoints - 1} and {pm.nv}"
        )
    for jid in range(1, pm.njoints):
        name = pm.names[jid]
        j = model.joint(name)
        qpos[pm.joints[jid].idx_q] = j.qposadr[0]
        dof[pm.joints[jid].idx_v] = j.dofadr[0]
        k, d, rest = springs[name]
        model.jnt_stiffness[j.id] = k
        model.dof_damping[j.dofadr[0]] = d
        model.qpos_spring[j.qposadr[0]] = rest
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
    model.opt.gravity[:] = pm.gravity.linear
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, robot.task.frame)
    if body < 0:
        raise ValueError(f"task frame {robot.task.frame!r} is not a link of {robot.source}")
    return MujocoTwin(model, mujoco.MjData(model), qpos, dof, body)
