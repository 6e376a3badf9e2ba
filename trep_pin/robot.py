r"""Robot model: a URDF arm on a compliant base, as seen by the controller.

A :class:`Robot` wraps a Pinocchio model and splits its coordinates into

* ``k`` compliant **base** coordinates :math:`\xi` (1-DoF prismatic or
  revolute joints, each with stiffness and damping), and
* ``n`` **arm** coordinates :math:`q` (every other 1-DoF joint),

and names a **task** (:class:`~trep_pin.task.Task`: a frame and ``m``
controlled world axes).  :meth:`Robot.kinematics` is a pure function of its
arguments: it updates Pinocchio once at :math:`(\xi, q)` and returns every
configuration-dependent quantity of the paper as a frozen :class:`Kinematics`,
the deflection :math:`\Delta\xi = \xi - \xi_{eq}` measured from the
equilibrium it is given.  Equation numbers refer to the paper, as restated
in ``docs/method.md``.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import linalg
from .compliance import base_compliance
from .exceptions import DimensionError, ModelError
from .kinematics import Kinematics, check_task, update
from .redundancy import algorithmic_measure, cofactor_null_vector, minor_columns
from .task import Task
from .urdf import load_model

__all__ = ["Kinematics", "Robot"]


def _frame_id(model: pin.Model, name: str, source) -> int:
    """Index of the task frame ``name``; where a link and a joint share the name, the link's."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        frames = [f.name for f in model.frames if f.name != "universe"]
        raise ModelError(
            f"{source}: task frame {name!r} does not exist; frames are {frames}", field="task.frame"
        )
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    if len(ids) == 1 or len(bodies) == 1:
        return bodies[0] if bodies else ids[0]
    kinds = ", ".join(model.frames[i].type.name.lower().replace("_", " ") for i in ids)
    raise ModelError(
        f"{source}: task frame {name!r} names {len(ids)} frames ({kinds}) and not one link "
        "among them; expected a unique frame name: rename them in the URDF",
        field="task.frame",
    )


def _check_joints(model: pin.Model, base_joints: tuple[str, ...], source) -> None:
    """Every joint 1-DoF; the base joints exist and are prismatic or revolute."""
    if not base_joints:
        raise ModelError(
            f"{source}: expected at least one compliant base joint", field="base.joints"
        )
    twice = sorted({b for b in base_joints if base_joints.count(b) > 1})
    if twice:
        raise ModelError(
            f"{source}: base joint {twice[0]!r} given twice; expected each compliant joint once",
            field="base.joints",
        )
    names = list(model.names)
    joint_types = {}
    for jid in range(1, model.njoints):
        j = model.joints[jid]
        joint_types[names[jid]] = j.shortname()
        if j.nq != 1 or j.nv != 1:
            raise ModelError(
                f"{source}: joint {names[jid]!r} ({j.shortname()}) has nq={j.nq}, nv={j.nv}; "
                "expected 1-DoF revolute or prismatic joints (Robot.from_urdf loads "
                "continuous joints as revolute; floating, planar and spherical joints are "
                "not supported)",
                field="urdf",
            )
    for b in base_joints:
        if b not in joint_types:
            raise ModelError(
                f"{source}: base joint {b!r} does not exist; movable joints are "
                f"{list(joint_types)}",
                field="base.joints",
            )
        if not ("P" in joint_types[b] or "R" in joint_types[b]):
            raise ModelError(
                f"{source}: base joint {b!r} must be prismatic or revolute", field="base.joints"
            )


#: The robot's arrays, read-only: the limits the guard, the servo, the end stops and the
#: judging of a run share, the base's stiffness and damping, the coordinates' indices.
READ_ONLY = ("base_q", "base_v", "arm_q", "arm_v", "K_b", "D_b", "q_min", "q_max", "dq_max",
             "tau_max", "xi_min", "xi_max")  # fmt: skip


def _block(rows, cols):
    """Index of a matrix block, from slices or index arrays."""
    if isinstance(rows, slice) and isinstance(cols, slice):
        return rows, cols
    as_idx = [np.arange(i.start, i.stop) if isinstance(i, slice) else i for i in (rows, cols)]
    return np.ix_(*as_idx)


class Robot:
    r"""A Pinocchio model split into compliant base and arm, with a task.

    Args:
        model: Pinocchio model of the whole system (base joints included).
        base_joints: Names of the compliant base joints (1-DoF prismatic or
            revolute), in the order of :math:`\Delta\xi`.
        task: The controlled frame and axes.
        stiffness: :math:`K_b` [N/m, N m/rad]: scalar, k diagonal values or a
            k x k symmetric matrix.
        damping: :math:`D_b` [N s/m, N m s/rad], same forms.
        source: Where the model came from (for messages and records).
        locked_joints: ``{joint name: value}`` of the URDF's joints that the
            model holds fixed (for records and the recording).
    """

    def __init__(
        self,
        model: pin.Model,
        base_joints: list[str] | tuple[str, ...],
        task: Task,
        stiffness,
        damping,
        source: str | Path = "<model>",
        locked_joints: dict[str, float] | None = None,
    ):
        self.model = model
        #: Joints held fixed at a value, not in the model (see :meth:`from_urdf`).
        self.locked_joints = dict(locked_joints or {})
        self.data = model.createData()
        self._tip_data = model.createData()  # tip_position's own: kinematics() keeps self.data
        self.source = str(source)
        self.task = task
        base_joints = tuple(base_joints)
        _check_joints(model, base_joints, source)
        names = list(model.names)
        frame_id = _frame_id(model, task.frame, source)
        self.base_joints = base_joints
        self.arm_joints = tuple(n for n in names[1:] if n not in base_joints)
        if not self.arm_joints:
            raise ModelError(
                f"{source}: no arm joints left besides the base joints", field="base.joints"
            )
        bid = [model.getJointId(b) for b in base_joints]
        aid = [model.getJointId(a) for a in self.arm_joints]
        self.base_q = np.array([model.joints[i].idx_q for i in bid])
        self.base_v = np.array([model.joints[i].idx_v for i in bid])
        self.arm_q = np.array([model.joints[i].idx_q for i in aid])
        self.arm_v = np.array([model.joints[i].idx_v for i in aid])
        self.frame_id = frame_id
        check_task(model, frame_id, self.arm_q, self.arm_v, task, source)
        k = len(base_joints)
        self.K_b = linalg.symmetric_matrix(stiffness, k, "base stiffness", "base.stiffness")
        self.D_b = linalg.symmetric_matrix(damping, k, "base damping", "base.damping")
        self.q_min = model.lowerPositionLimit[self.arm_q].copy()
        self.q_max = model.upperPositionLimit[self.arm_q].copy()
        self.dq_max = model.velocityLimit[self.arm_v].copy()
        self.tau_max = model.effortLimit[self.arm_v].copy()
        self.xi_min = model.lowerPositionLimit[self.base_q].copy()
        self.xi_max = model.upperPositionLimit[self.base_q].copy()
        for name in READ_ONLY:  # a resolver that edits one in place would move every limit
            getattr(self, name).flags.writeable = False
        self._rows = linalg.fast_index(np.array(task.rows))
        self._oriented = bool(task.orientation_axes)
        self._bq, self._aq = linalg.fast_index(self.base_q), linalg.fast_index(self.arm_q)
        self._bv, self._av = linalg.fast_index(self.base_v), linalg.fast_index(self.arm_v)
        # blocks of the mass matrix (views when the indices are slices)
        self._Mbb = _block(self._bv, self._bv)
        self._Mbm = _block(self._bv, self._av)
        self._Mmm = _block(self._av, self._av)
        self._minor_cols = minor_columns(self.n) if self.n == self.m + 1 else None
        self._square = self.n == self.m + k

    # ------------------------------------------------------------------ build
    @classmethod
    def from_urdf(
        cls,
        urdf: str | Path,
        base_joints: list[str] | tuple[str, ...],
        task: Task,
        stiffness=None,
        damping=None,
        masses: dict[str, float] | None = None,
        locked_joints: dict[str, float] | None = None,
        joint_limits: dict[str, tuple[float, float]] | None = None,
    ) -> Robot:
        """Load a URDF whose compliant base joints are already in the file.

        Stiffness and damping default to the joints' ``<compliance>``
        elements (see :func:`trep_pin.urdf.read_compliance`); a value given here wins.
        Each must come from one or the other: a base joint without
        ``<compliance>``, or whose element lacks an attribute that is not
        given here, is an error (``stiffness="0"`` is a joint without spring).

        ``masses`` (``{link name: mass [kg]}``) replaces the ``<inertial>``
        mass of those links and scales their rotational inertia by the same
        factor (same shape and centre of mass, scaled density).  It is
        applied to the URDF text, before Pinocchio lumps the links of each
        joint body together.

        ``locked_joints`` (``{joint name: value [rad or m]}``) holds joints
        that are neither base nor arm, e.g. the fingers of a gripper, fixed
        at a value (``pinocchio.buildReducedModel``): their links stay in the
        model as rigid bodies.  A joint that mimics a locked joint
        (``<mimic>``) is locked with it, at ``multiplier * value + offset``;
        any other mimic joint must be locked too (trep-pin does not couple
        joints).  The locks, mimics included, are in :attr:`locked_joints`.

        A ``continuous`` joint is loaded as a revolute joint without position
        limits (``q_min = -inf``, ``q_max = inf``), one coordinate, the angle.

        ``joint_limits`` (``{arm joint name: (lower, upper)}`` [rad or m])
        replaces those joints' position limits in the model, and so in
        ``q_min``, ``q_max`` (:func:`trep_pin.urdf.set_position_limits`;
        :class:`~trep_pin.exceptions.JointLimitError` names the joint).
        """
        base_joints = tuple(base_joints)
        model, path, compliance, locks = load_model(
            urdf, base_joints, masses, locked_joints, joint_limits
        )
        stiffness, damping = base_compliance(
            compliance, base_joints, stiffness, damping, path, set(model.names), set(locks)
        )
        return cls(model, base_joints, task, stiffness, damping, source=path, locked_joints=locks)

    # ------------------------------------------------------------ dimensions
    @property
    def n(self) -> int:
        """Number of arm joints."""
        return len(self.arm_joints)

    @property
    def m(self) -> int:
        """Number of task coordinates."""
        return len(self.task.axes)

    @property
    def k(self) -> int:
        """Number of compliant base coordinates."""
        return len(self.base_joints)

    def is_prismatic(self, joint: str) -> bool:
        """Whether a joint of the model (base or arm) is prismatic; else it is revolute."""
        return "P" in self.model.joints[self.model.getJointId(joint)].shortname()

    def show_value(self, joint: str, value: float, decimals: int = 1) -> str:
        """A value of a joint as one reads it: in degrees (revolute) or millimetres (prismatic)."""
        if self.is_prismatic(joint):
            return f"{value * 1e3:.{decimals}f} mm"
        return f"{math.degrees(value):.{decimals}f} deg"

    @property
    def deflection_unit(self) -> str:
        """Unit of the base deflection: ``m`` (prismatic base), ``rad`` (revolute) or ``m, rad``."""
        kinds = {self.is_prismatic(b) for b in self.base_joints}
        return {frozenset({True}): "m", frozenset({False}): "rad"}.get(frozenset(kinds), "m, rad")

    @property
    def total_mass(self) -> float:
        """Mass of everything the base carries [kg]."""
        return float(sum(i.mass for i in self.model.inertias))

    def __repr__(self) -> str:
        return (
            f"Robot({Path(self.source).name!r}, base={list(self.base_joints)}, "
            f"arm={list(self.arm_joints)}, task={self.task.frame}:{''.join(self.task.axes)})"
        )

    # -------------------------------------------------------- configurations
    def full_q(self, xi: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Pinocchio configuration from base coordinates and arm joints."""
        x = np.empty(self.model.nq)
        x[self._bq] = xi
        x[self._aq] = q
        return x

    def full_v(self, xi_rate: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Pinocchio velocity from base and arm velocities."""
        v = np.empty(self.model.nv)
        v[self._bv] = xi_rate
        v[self._av] = dq
        return v

    def check_arm(self, q, what: str = "q", field: str | None = None) -> np.ndarray:
        """Validate an arm configuration's length; returns it as an array."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape[0] != self.n:
            raise DimensionError(
                f"{what}: expected {self.n} values for arm joints {list(self.arm_joints)}, "
                f"got {q.shape[0]}",
                field=field,
            )
        return q

    # ------------------------------------------------------------- kinematics
    def tip_position(self, xi: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Task coordinates of the end tip with the base at ``xi`` [m, rad] (see :class:`Task`)."""
        return self._task_coordinates(self._tip_placement(xi, q))

    def tip_rotation(self, xi: np.ndarray, q: np.ndarray) -> np.ndarray:
        """World rotation :math:`R_{world,tip}` of the task frame with the base at ``xi``."""
        return self._tip_placement(xi, q).rotation.copy()

    def _tip_placement(self, xi: np.ndarray, q: np.ndarray) -> pin.SE3:
        """The task frame's world placement, computed in data of its own: what
        :meth:`kinematics` computed in ``self.data`` is left as it was."""
        data = self._tip_data
        pin.framesForwardKinematics(self.model, data, self.full_q(xi, q))
        return data.oMf[self.frame_id]

    def _task_coordinates(self, T_world_tip: pin.SE3) -> np.ndarray:
        """:meth:`Task.coordinates <trep_pin.task.Task.coordinates>` of a placement of the
        task frame, its rows selected as :meth:`kinematics` selects them."""
        if not self._oriented:
            return T_world_tip.translation[self._rows].copy()
        R = T_world_tip.rotation
        return np.concatenate((T_world_tip.translation, pin.log3(R)))[self._rows]

    def kinematics(
        self, xi: np.ndarray, q: np.ndarray, xi_eq: np.ndarray | None = None
    ) -> Kinematics:
        r"""Every quantity of the paper at :math:`(\xi, q)`, from one Pinocchio update.

        A function of its arguments alone: ``xi_eq`` is the static equilibrium
        the deflection :math:`\Delta\xi = \xi - \xi_{eq}` is measured from
        (default 0, the spring's unloaded rest; under gravity
        :func:`trep_pin.equilibrium.static_equilibrium` gives it).
        """
        model, data, fid = self.model, self.data, self.frame_id
        x, signs, minors = self._kinematics_buffers
        x[self._bq] = xi
        x[self._aq] = q
        T_world_tip, J6, M = update(model, data, x, fid)
        Jt = J6[self._rows]
        J = Jt[:, self._av]
        H_bm = M[self._Mbm]
        n_b = None
        if signs is not None:  # cofactor_null_vector: its minors gathered and factorised at once
            n_b = signs * linalg.dets(J6.take(minors))
            # n = m + 1 > 3: from the same minors, Cauchy-Binet det(J J^T) = sum of the squared
            # m x m minors, and for k = 1 the expansion of det [J; H_bm] along its last row
            det_JJt = float(n_b @ n_b)
        else:
            if self._minor_cols is not None:
                n_b = cofactor_null_vector(J, self._minor_cols)
            det_JJt = linalg.det(J @ J.T)
        if self._square:
            J_vs = np.concatenate((J, H_bm))
            det_Jvs = float(H_bm[0] @ n_b) if signs is not None else linalg.det(J_vs)
            as_measure = abs(det_Jvs)
        else:
            J_vs, det_Jvs = None, float("nan")
            as_measure = algorithmic_measure(J, H_bm)
        xi = np.array(xi, dtype=float)
        p = self._task_coordinates(T_world_tip)
        return Kinematics(
            xi,
            xi.copy() if xi_eq is None else xi - xi_eq,
            np.array(q, dtype=float),
            p,
            J,
            Jt[:, self._bv],
            M[self._Mbb],
            H_bm,
            M[self._Mmm],
            self.K_b,
            self.D_b,
            det_JJt,
            J_vs,
            det_Jvs,
            n_b,
            as_measure,
            T_world_tip.rotation.copy(),
        )

    @functools.cached_property
    def _kinematics_buffers(self) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        """For :meth:`kinematics`: its configuration buffer and, where
        :func:`cofactor_null_vector` takes its general branch (``n = m + 1 > 3``),
        the signs of the minors and their entries as flat indices into the 6-D
        frame Jacobian: ``J6.take(minors)[i] = J[:, cols[i]]``, ``J`` its task rows
        and arm columns, ``cols[i]`` every column but ``i``."""
        m, n = self.m, self.n
        x = np.empty(self.model.nq)
        if not (n == m + 1 and m > 2):
            return x, None, None
        signs = (-1.0) ** (m + np.arange(n))
        nv = self.model.nv
        rows = np.arange(6)[self._rows]
        cols = np.arange(nv)[self._av][minor_columns(n)]  # (n, m): model columns of minor i
        minors = rows[None, :, None] * nv + cols[:, None, :]  # (n, m, m)
        return x, signs, minors
