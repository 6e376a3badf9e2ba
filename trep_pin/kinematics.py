r"""The quantities of one instant: :class:`Kinematics`, what :meth:`Robot.kinematics
<trep_pin.robot.Robot.kinematics>` computes from one Pinocchio update (:func:`update`)
and every resolver is given."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin

from .exceptions import ModelError
from .task import TASK_AXES

__all__ = ["Kinematics", "mass_matrix", "check_task", "task_reach", "update"]


class Kinematics(NamedTuple):
    r"""Configuration-dependent quantities at one instant (one Pinocchio update).

    Shapes: ``n`` arm joints, ``m`` task coordinates, ``k`` base coordinates.

    Attributes:
        xi: Base coordinates :math:`\xi` [m or rad], shape (k,).
        dxi: Base deflection from equilibrium :math:`\Delta\xi` [m or rad], (k,).
        q: Arm joint positions [rad or m], shape (n,).
        p: Task coordinates of the end tip, with the base deflected, (m,):
            positions [m] and, for orientation axes, components of
            :math:`\log_3 R` [rad] (see :class:`~trep_pin.task.Task`).
        J: End-tip Jacobian w.r.t. the arm joints, eq. (5), (m, n): rows in
            the order of ``task.axes``, world-aligned (linear velocity of the
            tip, angular velocity in world axes).
        J_base: End-tip Jacobian w.r.t. the base coordinates, (m, k).
        H_b: Base inertia, eq. (1), (k, k).
        H_bm: Inertia coupling matrix, eq. (1), (k, n).
        H_m: Arm inertia, eq. (1), (n, n).
        K_b: Base stiffness, (k, k).
        D_b: Base damping, (k, k).
        det_JJt: :math:`\det(J J^T)`, zero at kinematic singularities.
        J_vs: :math:`[J; H_{bm}]` of eq. (8) when it is square, else ``None``.
        det_Jvs: :math:`\det J_{vs}`, zero at algorithmic singularities;
            ``nan`` when :math:`J_{vs}` is not square.
        n_b: Smooth null vector :math:`\tilde n_b` of :math:`J` (signed
            cofactors, eq. (21) for TREP-R) when ``n - m == 1``, else ``None``.
            :math:`J \tilde n_b = 0` and :math:`\det J_{vs} = H_{bm}\tilde n_b`.
        as_measure: Algorithmic-singularity measure :math:`w_{as} \ge 0`, any
            ``n``, ``m``, ``k`` (see :func:`trep_pin.redundancy.algorithmic_measure`):
            :math:`\sqrt{\det(JJ^T)\det(H_{bm}PH_{bm}^T)}` when
            ``k <= n - m``, which is :math:`|\det J_{vs}|` when :math:`J_{vs}`
            is square; for ``k > n - m`` the determinant is replaced by the
            product of the ``n - m`` nonzero eigenvalues.  Zero at algorithmic
            (and kinematic) singularities; ``nan`` when ``n <= m``.
        R: World rotation of the task frame :math:`R_{world,tip}`, (3, 3).
    """

    xi: np.ndarray
    dxi: np.ndarray
    q: np.ndarray
    p: np.ndarray
    J: np.ndarray
    J_base: np.ndarray
    H_b: np.ndarray
    H_bm: np.ndarray
    H_m: np.ndarray
    K_b: np.ndarray
    D_b: np.ndarray
    det_JJt: float
    J_vs: np.ndarray | None
    det_Jvs: float
    n_b: np.ndarray | None
    as_measure: float = float("nan")
    R: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.J.shape[1]

    @property
    def m(self) -> int:
        return self.J.shape[0]

    @property
    def k(self) -> int:
        return self.H_bm.shape[0]


#: Pinocchio's CRBA convention that also leaves the joint Jacobians in ``data.J`` (and
#: the joint placements in ``data.oMi``), where the package's Pinocchio has it; else
#: :func:`update` computes the Jacobians first (one more pass over the tree).
_CRBA_WORLD = getattr(getattr(pin, "Convention", None), "WORLD", None)


def update(model: pin.Model, data: pin.Data, x: np.ndarray, frame_id: int):
    """One Pinocchio update at ``x``: the frame's placement, its 6-D frame Jacobian
    (world-aligned) and the mass matrix ``(T, J6, M)``.

    CRBA in the world convention computes the joint Jacobians on its way
    (the same numbers as :func:`pinocchio.computeJointJacobians`), so the
    frame Jacobian needs no pass of its own.
    """
    if _CRBA_WORLD is None:
        pin.computeJointJacobians(model, data, x)
    M = mass_matrix(model, data, x)
    T = pin.updateFramePlacement(model, data, frame_id)
    return T, pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED), M


def mass_matrix(model: pin.Model, data: pin.Data, x: np.ndarray) -> np.ndarray:
    """The mass matrix at ``x`` by CRBA as :func:`update` runs it: the same numbers to the
    last bit wherever the package computes it."""
    if _CRBA_WORLD is None:
        return pin.crba(model, data, x)
    return pin.crba(model, data, x, _CRBA_WORLD)


def task_reach(model: pin.Model, frame_id: int, arm_q, arm_v, axes, samples: int = 16):
    """How the arm joints move the frame along the task ``axes`` (names of
    :data:`~trep_pin.task.TASK_AXES`) at ``samples`` configurations drawn (seeded) within
    the arm's limits (±π, rad or m, where a joint has none), the base at rest: the
    largest rank of the task Jacobian and the axes along which its row is zero at every
    one of them (no arm joint moves the frame along them)."""
    data = model.createData()
    lo = np.where(np.isfinite(model.lowerPositionLimit), model.lowerPositionLimit, -np.pi)
    hi = np.where(np.isfinite(model.upperPositionLimit), model.upperPositionLimit, np.pi)
    rng = np.random.default_rng(0)
    rows = [TASK_AXES.index(a) for a in axes]
    Js = np.empty((samples, len(rows), len(arm_v)))
    for i in range(samples):
        x = np.zeros(model.nq)
        x[arm_q] = rng.uniform(lo[arm_q], hi[arm_q])
        pin.computeJointJacobians(model, data, x)
        pin.updateFramePlacements(model, data)
        Js[i] = pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED)[rows][:, arm_v]
    tol = 1e-9 * max(1.0, float(np.abs(Js).max(initial=0.0)))
    moved = (np.abs(Js) > tol).any(axis=(0, 2))
    sv = np.linalg.svd(Js, compute_uv=False)
    rank = int((sv > tol).sum(axis=1).max(initial=0))
    return rank, [a for a, m in zip(axes, moved) if not m]


def check_task(model: pin.Model, frame_id: int, arm_q, arm_v, task, source) -> None:
    """The arm joints move the task frame along every axis of ``task``, independently
    somewhere (:func:`task_reach`; with fewer joints than axes, as far as they can).

    Raises:
        ModelError: Not so (``field`` ``task.axes`` for axes no joint moves the frame
            along, ``task.frame`` otherwise).
    """
    rank, unmoved = task_reach(model, frame_id, arm_q, arm_v, task.axes)
    m = len(task.axes)
    if not unmoved and rank >= min(m, len(arm_v)):
        return
    what = f"no arm joint moves task frame {task.frame!r} along {', '.join(unmoved)}"
    if not unmoved:
        what = f"the arm joints do not move task frame {task.frame!r} along its {m} axes apart"
    raise ModelError(
        f"{source}: {what} (J has rank {rank} of {m} at every configuration tried across the "
        "joint ranges: det(J Jᵀ) is zero everywhere); expected a frame the arm joints move, "
        f"and task axes they move it along (of {list(task.axes)})",
        field="task.axes" if unmoved and len(unmoved) < m else "task.frame",
    )
