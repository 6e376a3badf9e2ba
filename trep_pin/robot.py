r"""Robot model: a URDF arm on a compliant base, as seen by the controller.

A :class:`Robot` wraps a Pinocchio model and splits its coordinates into

* ``k`` compliant **base** coordinates :math:`\Delta\xi` (1-DoF prismatic or
  revolute joints, each with stiffness and damping), and
* ``n`` **arm** coordinates :math:`q` (every other 1-DoF joint),

and names a **task**: a frame and the world axes along which its position
and orientation are controlled (``m`` task coordinates, see :class:`Task`).  One call to :meth:`Robot.kinematics`
updates Pinocchio once and returns every configuration-dependent quantity of
the paper as a frozen :class:`Kinematics`.

Equation numbers refer to the paper (see ``README.md``).
"""

from __future__ import annotations

import functools
import itertools
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from . import linalg, packages
from .exceptions import DimensionError, ModelError

POSITION_AXES = ("x", "y", "z")
ORIENTATION_AXES = ("rx", "ry", "rz")
#: Every task axis, in the row order of a 6-D frame Jacobian ``[linear; angular]``.
TASK_AXES = POSITION_AXES + ORIENTATION_AXES
AXES = POSITION_AXES  # the position axes (world x, y, z)


@dataclass(frozen=True)
class Task:
    r"""The controlled end-tip coordinates: position and orientation axes.

    **Frame convention.**  Every axis is a *world* axis at the task frame's
    origin (Pinocchio ``LOCAL_WORLD_ALIGNED``): ``x``, ``y``, ``z`` the tip
    position :math:`p` [m], ``rx``, ``ry``, ``rz`` the orientation, whose
    velocity is the tip's angular velocity :math:`\omega` in world axes
    [rad/s] (rows 3..5 of the frame Jacobian).  The task Jacobian ``J`` has
    one row per axis, in the order of ``axes``.

    **Task coordinates** (``Kinematics.p``, the recorded ``p_<axis>``): the
    position components, and for an orientation axis the component of the
    rotation vector :math:`\log_3 R` of the tip's world rotation
    :math:`R = R_{world,tip}` [rad].

    **Task error** (:meth:`error`), fed back in eq. (23)
    :math:`v_{ref} = v_d + K e`: :math:`p_d - p` on the position axes and,
    on the orientation axes, the components of the world-frame rotation
    vector

    .. math:: e_R = \log_3(R_d R^T),

    so that :math:`\dot e_R \approx \omega_d - \omega` and, with
    :math:`v_d = [\dot p_d; \omega_d]` in world axes, the error decays as
    :math:`e^{-K t}` in the linear regime.  With all three orientation axes
    this is the exact log-map error.  With a subset (e.g. ``rz`` only, a
    planar arm) the controlled components of :math:`e_R` are used: exact
    when the relative rotation :math:`R_d R^T` is about one controlled
    axis (always so for a planar arm's tip), an approximation otherwise.

    Attributes:
        frame: Name of the end-tip frame in the URDF (a link or a joint).
        axes: Controlled axes, distinct, among ``("x", "y", "z", "rx", "ry",
            "rz")``, in the order of the task coordinates, e.g. ``("x", "y")``
            or ``("x", "y", "z", "rx", "ry", "rz")`` for the full pose.
    """

    frame: str
    axes: tuple[str, ...] = ("x", "y")

    def __post_init__(self):
        axes = tuple(self.axes)
        if not axes:
            raise ModelError(f"task.axes: expected at least one of {list(TASK_AXES)}")
        for a in axes:
            if a not in TASK_AXES:
                raise ModelError(
                    f"task.axes: unknown axis {a!r}; expected one of {list(TASK_AXES)}"
                )
        if len(set(axes)) != len(axes):
            raise ModelError(f"task.axes: repeated axis in {list(axes)}")
        object.__setattr__(self, "axes", axes)

    @property
    def rows(self) -> list[int]:
        """Rows of a world-aligned 6-D frame Jacobian that the task keeps."""
        return [TASK_AXES.index(a) for a in self.axes]

    @property
    def position_index(self) -> list[int]:
        """Indices of the position axes among the task coordinates."""
        return [i for i, a in enumerate(self.axes) if a in POSITION_AXES]

    @property
    def orientation_index(self) -> list[int]:
        """Indices of the orientation axes among the task coordinates."""
        return [i for i, a in enumerate(self.axes) if a in ORIENTATION_AXES]

    @property
    def position_axes(self) -> tuple[str, ...]:
        """The position axes of the task, in task order."""
        return tuple(a for a in self.axes if a in POSITION_AXES)

    @property
    def orientation_axes(self) -> tuple[str, ...]:
        """The orientation axes of the task, in task order."""
        return tuple(a for a in self.axes if a in ORIENTATION_AXES)

    def coordinates(self, position: np.ndarray, R: np.ndarray) -> np.ndarray:
        r"""Task coordinates of a pose: position [m] and :math:`\log_3 R` [rad] components."""
        x6 = np.concatenate((np.asarray(position, dtype=float), pin.log3(R)))
        return x6[self.rows]

    def error(self, pd: np.ndarray, p: np.ndarray, R_d=None, R=None) -> np.ndarray:
        r"""Task error :math:`e`: :math:`p_d - p`, orientation rows :math:`\log_3(R_d R^T)`.

        Args:
            pd: Desired task coordinates, shape (m,).
            p: Actual task coordinates, shape (m,).
            R_d: Desired world rotation of the task frame (needed with
                orientation axes).
            R: Actual world rotation of the task frame (same).
        """
        e = pd - p
        oi = self.orientation_index
        if oi:
            if R_d is None or R is None:
                raise DimensionError(
                    f"task error: the task has orientation axes {list(self.orientation_axes)}; "
                    "expected the desired and actual rotations"
                )
            comps = [TASK_AXES.index(self.axes[i]) - 3 for i in oi]
            e[oi] = pin.log3(R_d @ R.T)[comps]
        return e


class Kinematics(NamedTuple):
    r"""Configuration-dependent quantities at one instant (one Pinocchio update).

    Shapes: ``n`` arm joints, ``m`` task coordinates, ``k`` base coordinates.

    Attributes:
        xi: Base coordinates :math:`\xi` [m or rad], shape (k,).
        dxi: Base deflection from equilibrium :math:`\Delta\xi` [m or rad], (k,).
        q: Arm joint positions [rad or m], shape (n,).
        p: Task coordinates of the end tip, with the base deflected, (m,):
            positions [m] and, for orientation axes, components of
            :math:`\log_3 R` [rad] (see :class:`Task`).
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
            ``n``, ``m``, ``k`` (see :func:`algorithmic_measure`):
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


def cofactor_null_vector(J: np.ndarray, _cols: np.ndarray | None = None) -> np.ndarray:
    r"""Smooth null vector of an ``m x (m+1)`` matrix: its signed maximal minors.

    .. math:: \tilde n_i = (-1)^{m+i}\,\det J_{[:, \neq i]}\quad (i = 0..m)

    Laplace expansion gives :math:`J\tilde n = 0` and, for any row ``h``,
    :math:`\det [J; h] = h\cdot\tilde n`.  The entries are polynomials in the
    entries of ``J``, so :math:`\tilde n` is smooth and does not flip sign the
    way an SVD null vector can.  For a planar 3R arm this is eq. (21).

    Args:
        J: Matrix of shape ``(m, m + 1)``.
        _cols: Precomputed column indices (internal, for speed).
    """
    m, n = J.shape
    if n != m + 1:
        raise DimensionError(f"cofactor null vector needs an m x (m+1) matrix, got {m} x {n}")
    cols = _minor_columns(n) if _cols is None else _cols
    if m == 2:  # the cross product of the two rows (eq. 21 for a planar 3R arm)
        (a, b, c), (d, e, f) = J.tolist()
        return np.array((b * f - c * e, c * d - a * f, a * e - b * d))
    if m == 1:
        a, b = J[0].tolist()
        return np.array((-b, a))
    minors = np.linalg.det(np.transpose(J[:, cols], (1, 0, 2)))
    signs = (-1.0) ** (m + np.arange(n))
    return signs * minors


def _minor_columns(n: int) -> np.ndarray:
    return np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=int)


def algorithmic_measure(J: np.ndarray, H_bm: np.ndarray) -> float:
    r"""Algorithmic-singularity measure :math:`w_{as}` for any ``n``, ``m``, ``k``.

    With :math:`P = I - J^+J`, :math:`r = \min(k, n - m)` and
    :math:`\lambda_1 \ge \dots \ge \lambda_k` the eigenvalues of the
    (positive semi-definite) null-space coupling :math:`H_{bm} P H_{bm}^T`:

    .. math:: w_{as} = \sqrt{\det(J J^T)\;\prod_{i=1}^{r} \lambda_i}
              = \Big(\sum_{S} \det J_{vs}[S]^2\Big)^{1/2},

    the sum running over the maximal square submatrices of
    :math:`J_{vs} = [J; H_{bm}]` that keep every row of :math:`J`.  Cases:

    * ``k = n - m`` (square :math:`J_{vs}`): :math:`w_{as} = |\det J_{vs}|`,
      because the Schur complement of :math:`JJ^T` in
      :math:`J_{vs}J_{vs}^T` is :math:`H_{bm} P H_{bm}^T`, so
      :math:`\det J_{vs}^2 = \det(JJ^T)\det(H_{bm}PH_{bm}^T)`.
    * ``k < n - m``: the same Schur complement gives
      :math:`w_{as} = \sqrt{\det(J_{vs}J_{vs}^T)}` (Cauchy–Binet: the sum of
      the squared maximal minors of the wide :math:`J_{vs}`): the volume
      of :math:`J_{vs}`, as Yoshikawa's manipulability
      :math:`\sqrt{\det JJ^T}` is that of :math:`J`.
    * ``k > n - m`` (suppression only partial): :math:`H_{bm}PH_{bm}^T` has
      rank at most ``n - m`` and its ``n - m`` nonzero eigenvalues count:
      :math:`w_{as}^2 = \sum_{|S| = n-m} \det [J; H_{bm}[S]]^2`, over the
      subsets ``S`` of ``n - m`` base rows.

    So :math:`w_{as}` is a polynomial's square root in the entries of
    :math:`J` and :math:`H_{bm}` (continuous, also through kinematic
    singularities where :math:`P` jumps), it is zero exactly where
    :math:`J` loses rank or the null-space motion loses its hold on some
    base direction it could control (:math:`H_{bm}P` of rank below ``r``),
    and its unit is that of :math:`\det J_{vs}` (kg m^3 on TREP-R).  It is
    unsigned: only a square :math:`J_{vs}` has a sign, in ``det_Jvs``.

    Returns ``nan`` when ``n <= m`` (no null space, no measure).
    """
    m, n = J.shape
    k = H_bm.shape[0]
    if n <= m:
        return float("nan")
    J_vs = np.concatenate((J, H_bm))
    if k == n - m:
        return abs(linalg.det(J_vs))
    if k < n - m:
        G = J_vs @ J_vs.T
        g = linalg.det(G)
        if g > 1e-8 * math.prod(G.diagonal().tolist()):  # well inside Hadamard's bound
            return math.sqrt(g)
        # near a singularity the Gram determinant keeps only half the digits: minors
        minors = np.linalg.det(np.swapaxes(J_vs.T[_subsets(n, m + k)], 1, 2))
    else:  # every n x n submatrix [J; H_bm[S]], |S| = n - m
        minors = np.linalg.det(J_vs[_rows_with_J(m, k, n - m)])
    return math.sqrt(float(minors @ minors))


@functools.lru_cache(maxsize=64)
def _subsets(count: int, size: int) -> np.ndarray:
    """All ``size``-subsets of ``range(count)``, one a row, in lexicographic order."""
    return np.array(list(itertools.combinations(range(count), size)), dtype=int)


@functools.lru_cache(maxsize=64)
def _rows_with_J(m: int, k: int, r: int) -> np.ndarray:
    """Row indices into ``[J; H_bm]`` of ``[J; H_bm[S]]``, one row per ``r``-subset ``S``."""
    S = _subsets(k, r)
    return np.hstack((np.broadcast_to(np.arange(m), (S.shape[0], m)), m + S))


def read_compliance(urdf_path: str | Path) -> dict[str, tuple[float, float]]:
    """Read ``<compliance stiffness=".." damping=".."/>`` elements of URDF joints.

    This element is trep-pin's one place for the stiffness [N/m or N m/rad]
    and damping [N s/m or N m s/rad] of a compliant joint; other URDF tools
    ignore it.  Returns ``{joint name: (stiffness, damping)}``.
    """
    path = Path(urdf_path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"{path}: cannot read URDF: {exc}") from exc
    return _compliance(root, path)


def _compliance(root: ET.Element, path: Path) -> dict[str, tuple[float, float]]:
    """:func:`read_compliance` of a parsed URDF (``path`` for messages)."""
    out = {}
    for joint in root.iter("joint"):
        c = joint.find("compliance")
        if c is None:
            continue
        name = joint.get("name")
        try:
            out[name] = (float(c.get("stiffness", "0")), float(c.get("damping", "0")))
        except ValueError as exc:
            raise ModelError(
                f"{path}: joint {name!r}: <compliance> stiffness and damping must be numbers"
            ) from exc
    return out


#: Position limit written for a ``continuous`` joint loaded as revolute [rad];
#: the model's limits are then set to infinity.
_UNLIMITED = 1.0e9


def _set_masses(root: ET.Element, masses: dict[str, float], path: Path) -> None:
    """Replace link masses in a URDF tree, scaling the inertia with them."""
    links = {link.get("name"): link for link in root.iter("link")}
    for name, mass in masses.items():
        if name not in links:
            raise ModelError(
                f"{path}: masses: link {name!r} does not exist; links are {list(links)}"
            )
        el = links[name].find("inertial/mass")
        old = float(el.get("value", "0")) if el is not None else 0.0
        if not old > 0.0 or not float(mass) > 0.0:
            raise ModelError(
                f"{path}: masses: link {name!r}: expected a positive mass [kg] "
                f"replacing a positive <inertial> mass, got {mass} for {old}"
            )
        el.set("value", repr(float(mass)))
        inertia = links[name].find("inertial/inertia")
        for key in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if inertia is not None and inertia.get(key) is not None:
                inertia.set(key, repr(float(inertia.get(key)) * float(mass) / old))


def _check_inertials(root: ET.Element, path: Path) -> None:
    """Refuse a link whose ``<inertial>`` is not a physical body, naming the link.

    Expected: a finite mass >= 0 [kg] and a finite, symmetric positive
    semi-definite rotational inertia [kg m^2] (a point mass has a zero
    inertia).  A zero mass is a massless link (a tool or sensor frame, such
    as the UR arms' ``tool0``) only with a zero inertia.
    """
    keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        where = f"{path}: link {link.get('name')!r}: <inertial>"
        el = inertial.find("mass")
        text = el.get("value", "") if el is not None else "0"
        el = inertial.find("inertia")
        given = {k: el.get(k, "0") if el is not None else "0" for k in keys}
        try:
            mass = float(text)
            xx, xy, xz, yy, yz, zz = (float(given[k]) for k in keys)
        except ValueError:
            raise ModelError(
                f"{where}: expected numbers, got mass {text!r} and inertia {given}"
            ) from None
        inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        if not (math.isfinite(mass) and mass >= 0.0 and np.all(np.isfinite(inertia))):
            raise ModelError(
                f"{where}: expected a finite mass >= 0 [kg] and a finite inertia, got mass "
                f"{text} and inertia {given}"
            )
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() < -1e-9 * float(np.abs(eig).max()) - 1e-12:  # beyond rounding
            raise ModelError(
                f"{where}: the inertia is not positive semi-definite (eigenvalues "
                f"{[float(f'{e:.4g}') for e in eig]} kg m^2); expected a physical body"
            )
        if mass == 0.0 and np.any(inertia != 0.0):
            raise ModelError(
                f"{where}: a zero mass with a nonzero inertia {given}; expected a mass > 0 [kg], "
                "or a zero inertia for a massless link"
            )


def _check_moving_inertia(model: pin.Model, path: Path) -> None:
    """Refuse a model in which some joint moves no mass: a singular joint-space inertia.

    The inertia matrix :math:`M(q)` of eq. (1) must be positive definite for
    the forward dynamics (ABA); it is checked at the neutral configuration.
    A joint whose links beyond it carry no mass and no inertia about its
    axis makes it singular.  (Statics need no such check: a run does, see
    :func:`trep_pin.recipe.build_robot`.)
    """
    M = pin.crba(model, model.createData(), pin.neutral(model))
    M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
    eig, vec = np.linalg.eigh(M)
    if model.nv and not eig[0] > 1e-12 * max(float(eig[-1]), 0.0):
        i = int(np.argmax(np.abs(vec[:, 0])))
        joint = next(
            model.names[j]
            for j in range(1, model.njoints)
            if model.idx_vs[j] <= i < model.idx_vs[j] + model.nvs[j]
        )
        raise ModelError(
            f"{path}: joint {joint!r} moves no mass: the joint-space inertia matrix is singular "
            f"(smallest eigenvalue {eig[0]:.3g} of {eig[-1]:.3g}); expected the links it carries "
            "to have a mass > 0 or an inertia about its axis"
        )


def _continuous_to_revolute(root: ET.Element) -> list[str]:
    """Make ``continuous`` joints revolute (one coordinate); returns their names."""
    names = []
    for joint in root.iter("joint"):
        if joint.get("type") != "continuous":
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
        limit.set("lower", repr(-_UNLIMITED))
        limit.set("upper", repr(_UNLIMITED))
        names.append(joint.get("name"))
    return names


def _locks(
    root: ET.Element, locked: dict[str, float], base_joints: tuple[str, ...], path: Path
) -> dict[str, float]:
    """Validate ``locked_joints`` against the URDF; add the mimics of locked joints."""
    joints = {j.get("name"): j for j in root.iter("joint")}
    movable = [n for n, j in joints.items() if j.get("type") not in ("fixed", "floating", "planar")]
    out = {}
    for name, value in locked.items():
        if name not in movable:
            raise ModelError(
                f"{path}: locked_joints: joint {name!r} does not exist or is fixed; movable "
                f"joints are {movable}"
            )
        if name in base_joints:
            raise ModelError(
                f"{path}: locked_joints: {name!r} is a base joint; it cannot be locked"
            )
        try:
            v = float(value)
        except (TypeError, ValueError):
            v = float("nan")
        if not math.isfinite(v):
            raise ModelError(
                f"{path}: locked_joints: {name}: expected a number [rad or m], got {value!r}"
            )
        limit = joints[name].find("limit")
        if joints[name].get("type") != "continuous" and limit is not None:
            lo, hi = float(limit.get("lower", "0")), float(limit.get("upper", "0"))
            if (lo, hi) != (0.0, 0.0) and not lo - 1e-12 <= v <= hi + 1e-12:
                raise ModelError(
                    f"{path}: locked_joints: {name} = {v} is outside its limits [{lo}, {hi}]"
                )
        out[name] = v
    for name, joint in joints.items():
        mimic = joint.find("mimic")
        if mimic is None or name in out or name in base_joints or name not in movable:
            continue  # a fixed joint's <mimic> moves nothing
        leader = mimic.get("joint")
        if leader not in out:
            raise ModelError(
                f"{path}: joint {name!r} mimics {leader!r}; trep-pin does not couple joints: "
                f"lock both in locked_joints (robot.locked_joints)"
            )
        out[name] = float(mimic.get("multiplier", "1")) * out[leader] + float(
            mimic.get("offset", "0")
        )
    return out


def _reduce(model: pin.Model, locks: dict[str, float], path: Path) -> pin.Model:
    """The model with ``locks`` held at their values (``pinocchio.buildReducedModel``).

    A locked joint named like a link (the SO-100's ``gripper``) is renamed
    for the reduction, which looks its frame up by name and cannot tell the
    two apart, and its frame gets its name back after.
    """
    q_ref = pin.neutral(model)
    ids = []
    names = [f.name for f in model.frames]
    renamed = {}
    for name, value in locks.items():
        if not model.existJointName(name):
            raise ModelError(f"{path}: locked_joints: {name!r} is not a joint of the model")
        jid = model.getJointId(name)
        joint = model.joints[jid]
        if joint.nq != 1:
            raise ModelError(f"{path}: locked_joints: {name!r} is not a 1-DoF joint")
        q_ref[joint.idx_q] = value
        ids.append(jid)
        if names.count(name) > 1:
            tmp = f"{name}#locked"
            while tmp in names:
                tmp += "#"
            model.names[jid] = tmp
            for i, f in enumerate(model.frames):
                if f.name == name and f.type == pin.FrameType.JOINT:
                    f.name = tmp
                    model.frames[i] = f
            renamed[tmp] = name
    reduced = pin.buildReducedModel(model, ids, q_ref)
    for i, f in enumerate(reduced.frames):
        if f.name in renamed:
            f.name = renamed[f.name]
            reduced.frames[i] = f
    return reduced


def _frame_id(model: pin.Model, name: str, source) -> int:
    """Index of the task frame ``name``; where a link and a joint share the name, the link's."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        frames = [f.name for f in model.frames if f.name != "universe"]
        raise ModelError(f"{source}: task frame {name!r} does not exist; frames are {frames}")
    bodies = [i for i in ids if model.frames[i].type == pin.FrameType.BODY]
    if len(ids) == 1 or len(bodies) == 1:
        return bodies[0] if bodies else ids[0]
    kinds = ", ".join(model.frames[i].type.name.lower().replace("_", " ") for i in ids)
    raise ModelError(
        f"{source}: task frame {name!r} names {len(ids)} frames ({kinds}) and not one link "
        "among them; expected a unique frame name: rename them in the URDF"
    )


def _fast_index(idx: np.ndarray):
    """A slice when the indices are contiguous and increasing (faster, a view)."""
    if idx.size and np.array_equal(idx, np.arange(idx[0], idx[0] + idx.size)):
        return slice(int(idx[0]), int(idx[0]) + idx.size)
    return idx


def _block(rows, cols):
    """Index of a matrix block, from slices or index arrays."""
    if isinstance(rows, slice) and isinstance(cols, slice):
        return rows, cols
    as_idx = [np.arange(i.start, i.stop) if isinstance(i, slice) else i for i in (rows, cols)]
    return np.ix_(*as_idx)


def _as_matrix(value, k: int, what: str) -> np.ndarray:
    """Scalar, length-k diagonal or k x k symmetric matrix -> k x k array."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.eye(k) * float(a)
    elif a.ndim == 1:
        if a.shape[0] != k:
            raise DimensionError(f"{what}: expected {k} diagonal values, got {a.shape[0]}")
        a = np.diag(a)
    elif a.shape != (k, k):
        raise DimensionError(f"{what}: expected a {k}x{k} matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{what}: expected finite numbers, got {a.tolist()}")
    if not np.allclose(a, a.T):
        raise ModelError(f"{what}: expected a symmetric matrix")
    if np.any(np.linalg.eigvalsh(a) < -1e-12):
        raise ModelError(f"{what}: expected a positive semi-definite matrix (no negative values)")
    return a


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
        self.source = str(source)
        self.task = task
        base_joints = tuple(base_joints)
        if not base_joints:
            raise ModelError(f"{source}: expected at least one compliant base joint")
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
                    "not supported)"
                )
        for b in base_joints:
            if b not in joint_types:
                raise ModelError(
                    f"{source}: base joint {b!r} does not exist; movable joints are "
                    f"{list(joint_types)}"
                )
            if not ("P" in joint_types[b] or "R" in joint_types[b]):
                raise ModelError(f"{source}: base joint {b!r} must be prismatic or revolute")
        frame_id = _frame_id(model, task.frame, source)
        self.base_joints = base_joints
        self.arm_joints = tuple(n for n in names[1:] if n not in base_joints)
        if not self.arm_joints:
            raise ModelError(f"{source}: no arm joints left besides the base joints")
        bid = [model.getJointId(b) for b in base_joints]
        aid = [model.getJointId(a) for a in self.arm_joints]
        self.base_q = np.array([model.joints[i].idx_q for i in bid])
        self.base_v = np.array([model.joints[i].idx_v for i in bid])
        self.arm_q = np.array([model.joints[i].idx_q for i in aid])
        self.arm_v = np.array([model.joints[i].idx_v for i in aid])
        self.frame_id = frame_id
        k = len(base_joints)
        self.K_b = _as_matrix(stiffness, k, "base stiffness")
        self.D_b = _as_matrix(damping, k, "base damping")
        # the equilibrium kinematics() measures Δξ from; a run sets it (trep_pin.equilibrium)
        self.xi_eq = np.zeros(k)
        self.q_min = model.lowerPositionLimit[self.arm_q].copy()
        self.q_max = model.upperPositionLimit[self.arm_q].copy()
        self.dq_max = model.velocityLimit[self.arm_v].copy()
        self.tau_max = model.effortLimit[self.arm_v].copy()
        self.xi_min = model.lowerPositionLimit[self.base_q].copy()
        self.xi_max = model.upperPositionLimit[self.base_q].copy()
        self._rows = _fast_index(np.array(task.rows))
        self._oriented = bool(task.orientation_axes)
        self._bq, self._aq = _fast_index(self.base_q), _fast_index(self.arm_q)
        self._bv, self._av = _fast_index(self.base_v), _fast_index(self.arm_v)
        # blocks of the mass matrix (views when the indices are slices)
        self._Mbb = _block(self._bv, self._bv)
        self._Mbm = _block(self._bv, self._av)
        self._Mmm = _block(self._av, self._av)
        self._minor_cols = _minor_columns(self.n) if self.n == self.m + 1 else None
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
        elements (see :func:`read_compliance`); a value given here wins.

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
        ``q_min``, ``q_max`` (:func:`trep_pin.limits.set_position_limits`;
        :class:`~trep_pin.limits.JointLimitError` names the joint).
        """
        path = packages.resolve(urdf, "URDF")  # a path, or a package:// URI
        if not path.is_file():
            raise ModelError(f"{path}: URDF file not found")
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as exc:
            raise ModelError(f"{path}: cannot read URDF: {exc}") from exc
        compliance = _compliance(root, path)
        kinds = {j.get("name"): j.get("type") for j in root.iter("joint")}
        for b in base_joints:
            if kinds.get(b) not in (None, "prismatic", "revolute"):
                raise ModelError(
                    f"{path}: base joint {b!r} is a {kinds[b]} joint; expected a prismatic or "
                    "revolute joint"
                )
        from .mount import warn_missing_meshes  # mount.py builds on this module

        warn_missing_meshes(path)
        if masses:
            _set_masses(root, masses, path)
        _check_inertials(root, path)
        continuous = _continuous_to_revolute(root)
        locks = _locks(root, locked_joints or {}, tuple(base_joints), path)
        try:
            if not masses and not continuous:
                model = pin.buildModelFromUrdf(str(path))
            else:
                model = pin.buildModelFromXML(ET.tostring(root, encoding="unicode"))
        except Exception as exc:  # Pinocchio raises ValueError or RuntimeError
            raise ModelError(f"{path}: Pinocchio cannot build a model: {exc}") from exc
        for name in continuous:
            if model.existJointName(name):
                jid = model.getJointId(name)
                i = model.joints[jid].idx_q
                model.lowerPositionLimit[i], model.upperPositionLimit[i] = -np.inf, np.inf
        if locks:
            model = _reduce(model, locks, path)
        base_joints = tuple(base_joints)
        if joint_limits:
            from .limits import set_position_limits

            set_position_limits(model, joint_limits, base_joints, str(path), locks)
        for b in base_joints:
            if b in compliance:
                continue
            if b in model.names and (stiffness is None or damping is None):
                raise ModelError(
                    f"{path}: base joint {b!r} has no <compliance stiffness=.. damping=../> "
                    "element; give stiffness and damping in the recipe (base.stiffness, "
                    "base.damping)"
                )
        if stiffness is None:
            stiffness = [compliance.get(b, (0.0, 0.0))[0] for b in base_joints]
        if damping is None:
            damping = [compliance.get(b, (0.0, 0.0))[1] for b in base_joints]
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

    def full_v(self, dxi: np.ndarray, dq: np.ndarray) -> np.ndarray:
        """Pinocchio velocity from base and arm velocities."""
        v = np.empty(self.model.nv)
        v[self._bv] = dxi
        v[self._av] = dq
        return v

    def check_arm(self, q, what: str = "q") -> np.ndarray:
        """Validate an arm configuration's length; returns it as an array."""
        q = np.asarray(q, dtype=float).reshape(-1)
        if q.shape[0] != self.n:
            raise DimensionError(
                f"{what}: expected {self.n} values for arm joints {list(self.arm_joints)}, "
                f"got {q.shape[0]}"
            )
        return q

    def equilibrium(self, q, xi_start=None) -> np.ndarray:
        r"""Static equilibrium :math:`\xi_{eq}(q)` of the base under gravity, arm held at ``q``.

        Solves :math:`K_b\xi + g_b(\xi, q) = 0` (see
        :func:`trep_pin.equilibrium.static_equilibrium`).  It does not change
        :attr:`xi_eq`, the equilibrium :meth:`kinematics` measures
        :math:`\Delta\xi` from (0, the unloaded rest, until a run sets it).
        """
        from .equilibrium import static_equilibrium  # equilibrium.py builds on this module

        return static_equilibrium(self, q, xi_start).xi

    # ------------------------------------------------------------- kinematics
    def tip_position(self, xi: np.ndarray, q: np.ndarray) -> np.ndarray:
        """Task coordinates of the end tip with the base at ``xi`` [m, rad] (see :class:`Task`)."""
        pin.framesForwardKinematics(self.model, self.data, self.full_q(xi, q))
        return self._task_coordinates(self.data.oMf[self.frame_id])

    def tip_rotation(self, xi: np.ndarray, q: np.ndarray) -> np.ndarray:
        """World rotation :math:`R_{world,tip}` of the task frame with the base at ``xi``."""
        pin.framesForwardKinematics(self.model, self.data, self.full_q(xi, q))
        return self.data.oMf[self.frame_id].rotation.copy()

    def _task_coordinates(self, T_world_tip: pin.SE3) -> np.ndarray:
        if not self._oriented:
            return T_world_tip.translation[self._rows].copy()
        return self.task.coordinates(T_world_tip.translation, T_world_tip.rotation)

    def kinematics(self, xi: np.ndarray, q: np.ndarray) -> Kinematics:
        """Update Pinocchio at (xi, q) and return every quantity of the paper."""
        model, data, fid = self.model, self.data, self.frame_id
        x, signs, minors = self._kinematics_buffers
        x[self._bq] = xi
        x[self._aq] = q
        pin.computeJointJacobians(model, data, x)  # also runs forward kinematics
        T_world_tip = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
        M = pin.crba(model, data, x)
        Jt = J6[self._rows]
        J = Jt[:, self._av]
        H_bm = M[self._Mbm]
        det_JJt = linalg.det(J @ J.T)
        if self._square:
            J_vs = np.concatenate((J, H_bm))
            det_Jvs = linalg.det(J_vs)
            as_measure = abs(det_Jvs)
        else:
            J_vs, det_Jvs = None, float("nan")
            as_measure = algorithmic_measure(J, H_bm)
        n_b = None
        if signs is not None:  # cofactor_null_vector: its minors gathered and factorised at once
            n_b = signs * linalg.dets(J6.take(minors))
        elif self._minor_cols is not None:
            n_b = cofactor_null_vector(J, self._minor_cols)
        xi = np.array(xi, dtype=float)
        R = T_world_tip.rotation
        if self._oriented:  # Task.coordinates
            p = np.concatenate((T_world_tip.translation, pin.log3(R)))[self._rows]
        else:
            p = T_world_tip.translation[self._rows].copy()
        return Kinematics(
            xi,
            xi - self.xi_eq,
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
            R.copy(),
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
        cols = np.arange(nv)[self._av][_minor_columns(n)]  # (n, m): model columns of minor i
        minors = rows[None, :, None] * nv + cols[:, None, :]  # (n, m, m)
        return x, signs, minors
