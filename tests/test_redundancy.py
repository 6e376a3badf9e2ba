"""General redundancy: any n arm joints, m task coordinates, k base coordinates.

Synthetic serial chains (URDF strings) on compliant bases of 1 to 5
coordinates, with (n, m, k) = (3, 2, 1) (TREP-R), (4, 2, 2), (5, 2, 2),
(7, 3, 1), (7, 3, 3), (4, 2, 3) and (7, 3, 5) (the last two partial:
k > n - m).  Checked: the algorithmic-singularity measure, the null-space
identities of every pinv_sc mode, the exact solution, the sign consistency
of the injected damping, the QP, refusals and warnings, and a short closed
loop.
"""

from __future__ import annotations

import itertools
import warnings
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from conftest import TREP_R_URDF

from trep_pin import Experiment, Hold, Robot, Simulator, Task, make_resolver, simulate
from trep_pin.exceptions import ResolverError
from trep_pin.metrics import summarize
from trep_pin.outputs import csv_columns
from trep_pin.paths import Reference
from trep_pin.redundancy import algorithmic_measure
from trep_pin.resolvers import (
    Gains,
    PartialSuppressionWarning,
    adjugate_apply,
    nullspace_projector,
    projector_form,
)
from trep_pin.resolvers.forms import identity
from trep_pin.resolvers.pseudoinverse import MODES, PinvSC, posture_terms

DT = 1e-3
AXIS = {"x": "1 0 0", "y": "0 1 0", "z": "0 0 1"}


def chain_urdf(base: list[tuple[str, str]], arm: list[tuple[str, str]]) -> str:
    """A serial chain: compliant base joints, then revolute arm joints, then a tip.

    Args:
        base: ``(type, axis)`` of each base joint, ``type`` prismatic or revolute.
        arm: ``(axis, offset)`` of each arm joint: its rotation axis and the
            ``xyz`` of its link, from this joint to the next.
    """
    parts = ['<robot name="chain">', '<link name="world"/>']
    parent = "world"

    def link(name, mass, com="0 0 0"):
        i = 1e-4 * mass
        return (
            f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
            f'<inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial></link>'
        )

    for i, (kind, axis) in enumerate(base):
        name = f"b{i}"
        lim = "0.05" if kind == "prismatic" else "0.3"
        parts.append(
            f'<joint name="base_{i}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{name}"/><axis xyz="{AXIS[axis]}"/>'
            f'<limit lower="-{lim}" upper="{lim}" effort="0" velocity="10"/></joint>'
        )
        parts.append(link(name, 0.5 if i == len(base) - 1 else 0.05))
        parent = name
    offset = "0 0 0"
    for i, (axis, next_offset) in enumerate(arm):
        name = f"l{i}"
        com = " ".join(str(0.5 * float(c)) for c in next_offset.split())
        parts.append(
            f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{name}"/><origin xyz="{offset}"/><axis xyz="{AXIS[axis]}"/>'
            '<limit lower="-2.9" upper="2.9" effort="5" velocity="6"/></joint>'
        )
        parts.append(link(name, 0.2 - 0.02 * i, com))
        parent, offset = name, next_offset
    parts.append(
        f'<joint name="tip_mount" type="fixed"><parent link="{parent}"/><child link="tip"/>'
        f'<origin xyz="{offset}"/></joint>'
    )
    parts += [link("tip", 0.05), "</robot>"]
    return "\n".join(parts)


def make_robot(base, arm, axes) -> Robot:
    model = pin.buildModelFromXML(chain_urdf(base, arm))
    k = len(base)
    stiffness = np.diag(np.linspace(200.0, 300.0, k))
    return Robot(model, [f"base_{i}" for i in range(k)], Task("tip", axes), stiffness, 0.3)


def planar(n: int) -> list[tuple[str, str]]:
    return [("z", f"{0.12 - 0.01 * i} 0 0") for i in range(n)]


def spatial7() -> list[tuple[str, str]]:
    axes = "zyzyzyz"
    offsets = ["0 0 0.1", "0.1 0 0", "0 0 0.1", "0.1 0 0", "0 0 0.08", "0.08 0 0", "0 0.05 0.05"]
    return list(zip(axes, offsets))


BASES = {
    1: [("prismatic", "x")],
    2: [("prismatic", "x"), ("prismatic", "y")],
    3: [("prismatic", "x"), ("prismatic", "y"), ("revolute", "z")],
    5: [("prismatic", a) for a in "xyz"] + [("revolute", "x"), ("revolute", "y")],
}
SYNTHETIC = {
    (4, 2, 2): (BASES[2], planar(4), ("x", "y")),
    (5, 2, 2): (BASES[2], planar(5), ("x", "y")),
    (7, 3, 1): (BASES[1], spatial7(), ("x", "y", "z")),
    (7, 3, 3): ([("prismatic", a) for a in "xyz"], spatial7(), ("x", "y", "z")),
    (4, 2, 3): (BASES[3], planar(4), ("x", "y")),
    (7, 3, 5): (BASES[5], spatial7(), ("x", "y", "z")),
}
CASES = [(3, 2, 1), *SYNTHETIC]
SQUARE = [c for c in CASES if c[2] == c[0] - c[1]]


@pytest.fixture(scope="module")
def robots() -> dict[tuple[int, int, int], Robot]:
    out = {(3, 2, 1): Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y")))}
    out.update({nmk: make_robot(*spec) for nmk, spec in SYNTHETIC.items()})
    return out


def configurations(robot: Robot, count: int, seed: int = 7):
    """Random (xi, q) inside the limits, away from them by a margin."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield (
            rng.uniform(0.3 * robot.xi_min, 0.3 * robot.xi_max),
            rng.uniform(robot.q_min + 0.1, robot.q_max - 0.1),
        )


def gains(robot: Robot) -> Gains:
    """The gains of these tests: K = I, G_b = 10 I [N s/m]."""
    return Gains(np.eye(robot.m), 10.0 * np.eye(robot.k))


def quiet_setup(robot: Robot, name: str, params=None):
    res = make_resolver(name, params)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PartialSuppressionWarning)
        res.setup(robot, DT, gains(robot))
    return res


def solve(res, kin, v, dxi):
    """One step of ``res`` (set up with :func:`gains`) measuring the deflection ``dxi``."""
    kin = kin._replace(dxi=np.asarray(dxi, dtype=float))
    return res.solve(kin, v, Reference(0.0, kin.p, v))


def injected_damping(res, kin) -> np.ndarray:
    """Gamma (k x k) with H_bm dq_n = Gamma G_b dxi, column by column (G_b = I)."""
    k = kin.k
    cols = [kin.H_bm @ res.null_motion(kin, e, np.eye(k))[0] for e in np.eye(k)]
    return np.column_stack(cols)


def test_dimensions(robots):
    for nmk, robot in robots.items():
        assert (robot.n, robot.m, robot.k) == nmk


# ---------------------------------------------------------------- the measure
def measure_by_eigenvalues(J, H) -> float:
    """sqrt(det(J Jᵀ) · product of the r largest eigenvalues of H P Hᵀ), r = min(k, n - m)."""
    m, n = J.shape
    P = np.eye(n) - np.linalg.pinv(J) @ J
    lam = np.sort(np.linalg.eigvalsh(H @ P @ H.T))[::-1][: min(H.shape[0], n - m)]
    return float(np.sqrt(max(np.linalg.det(J @ J.T) * np.prod(lam), 0.0)))


def measure_by_minors(J, H) -> float:
    """sqrt of the sum of squared maximal minors of [J; H] that keep every row of J."""
    m, n = J.shape
    k = H.shape[0]
    r = min(k, n - m)
    J_vs = np.vstack((J, H))
    total = 0.0
    for S in itertools.combinations(range(k), r):
        rows = [*range(m), *(m + i for i in S)]
        for T in itertools.combinations(range(n), m + r):
            total += np.linalg.det(J_vs[np.ix_(rows, T)]) ** 2
    return float(np.sqrt(total))


@pytest.mark.parametrize("nmk", CASES, ids=str)
def test_measure_identities(robots, nmk):
    robot = robots[nmk]
    for xi, q in configurations(robot, 10):
        kin = robot.kinematics(xi, q)
        w = kin.as_measure
        assert w > 0.0
        assert w == pytest.approx(algorithmic_measure(kin.J, kin.H_bm), rel=1e-12)
        assert w == pytest.approx(measure_by_eigenvalues(kin.J, kin.H_bm), rel=1e-6)
        assert w == pytest.approx(measure_by_minors(kin.J, kin.H_bm), rel=1e-9)
        if nmk in SQUARE:
            assert w == pytest.approx(abs(kin.det_Jvs), rel=1e-12)
            assert w == pytest.approx(abs(np.linalg.det(np.vstack((kin.J, kin.H_bm)))), rel=1e-9)
        else:
            assert np.isnan(kin.det_Jvs)
        if nmk[2] < nmk[0] - nmk[1]:  # wide J_vs: the volume sqrt(det(J_vs J_vsᵀ))
            J_vs = np.vstack((kin.J, kin.H_bm))
            assert w == pytest.approx(np.sqrt(np.linalg.det(J_vs @ J_vs.T)), rel=1e-9)


@pytest.mark.parametrize("shape", [(3, 2, 1), (4, 2, 2), (5, 2, 2), (7, 3, 1), (4, 2, 3)], ids=str)
def test_measure_vanishes_where_the_null_space_coupling_loses_rank(shape):
    """H_bm P of rank below r = min(k, n - m): a base direction out of the null motion's reach."""
    n, m, k = shape
    rng = np.random.default_rng(sum(shape))
    J = rng.normal(size=(m, n))
    H = rng.normal(size=(k, n))
    assert algorithmic_measure(J, H) > 1e-3
    N = np.linalg.svd(J)[2][m:].T  # orthonormal basis of the null space of J
    r = min(k, n - m)
    # keep the null-space part of H (H N, k x (n - m)) at rank r - 1, the rest random
    C = rng.normal(size=(k, r - 1)) @ rng.normal(size=(r - 1, n - m))
    H_sing = rng.normal(size=(k, m)) @ J + C @ N.T
    scale = np.linalg.norm(np.vstack((J, H_sing))) ** (m + r)
    assert algorithmic_measure(J, H_sing) < 1e-12 * scale
    assert measure_by_eigenvalues(J, H_sing) < 1e-6 * scale
    # and at a kinematic singularity (J of rank m - 1), whatever H
    J_sing = J.copy()
    J_sing[-1] = 2.0 * J[0]
    scale = np.linalg.norm(np.vstack((J_sing, H))) ** (m + r)
    assert algorithmic_measure(J_sing, H) < 1e-12 * scale


def test_measure_is_zero_and_continuous_at_the_stretched_arm(robots):
    """A kinematic singularity: P jumps there, the measure goes to zero continuously.

    Planar arm stretched along x: the x rows of J and of H_bm (the arm's CoM
    along the base's x) both vanish to first order, so w_as = O(eps^2).
    """
    robot = robots[(5, 2, 2)]
    xi = np.zeros(2)
    d = np.array([0.3, -0.5, 0.2, 0.4, -0.1])
    kins = [robot.kinematics(xi, eps * d) for eps in (0.0, 1e-4, 1e-3, 1e-2)]
    values = [kin.as_measure for kin in kins]
    assert values[0] == 0.0
    assert values[2] / values[1] == pytest.approx(100.0, rel=1e-3)
    assert values[3] / values[2] == pytest.approx(100.0, rel=0.02)
    P0, P1 = (nullspace_projector(kin.J) for kin in kins[:2])
    assert np.linalg.norm(P1 - P0) > 0.5  # while the projector jumps


def test_measure_vanishes_at_a_root_of_det_Jvs(robots):
    """(4, 2, 2): det J_vs changes sign on a segment; the measure is |det J_vs| -> 0 there."""
    robot = robots[(4, 2, 2)]
    xi = np.zeros(2)
    rng = np.random.default_rng(3)
    for _ in range(50):
        a, b = (rng.uniform(robot.q_min + 0.1, robot.q_max - 0.1) for _ in range(2))
        fa, fb = (robot.kinematics(xi, q).det_Jvs for q in (a, b))
        if fa * fb < 0:
            break
    else:
        pytest.fail("no sign change of det J_vs found")
    typical = max(abs(fa), abs(fb))
    for _ in range(60):
        c = 0.5 * (a + b)
        fc = robot.kinematics(xi, c).det_Jvs
        if fa * fc > 0:
            a, fa = c, fc
        else:
            b = c
    kin = robot.kinematics(xi, 0.5 * (a + b))
    assert kin.as_measure < 1e-9 * typical
    assert kin.det_JJt > 1e-6  # an algorithmic singularity, not a kinematic one


# ------------------------------------------------------------------- pinv_sc
@pytest.mark.parametrize("nmk", CASES, ids=str)
@pytest.mark.parametrize("mode", MODES)
def test_null_motion_stays_in_the_null_space(robots, nmk, mode):
    robot = robots[nmk]
    res = quiet_setup(robot, "pinv_sc", {"mode": mode, "b_b": 3.0, "lam": 1e-3})
    rng = np.random.default_rng(5)
    for xi, q in configurations(robot, 5):
        kin = robot.kinematics(xi, q)
        dxi = rng.normal(scale=1e-3, size=robot.k)
        dq_n, _ = res.null_motion(kin, dxi, 10.0 * np.eye(robot.k))
        assert np.isfinite(dq_n).all()
        tol = 1e-10 * np.linalg.norm(kin.J) * np.linalg.norm(dq_n)
        np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=tol)
        v = rng.normal(scale=0.02, size=robot.m)
        dq = solve(res, kin, v, dxi).dq
        np.testing.assert_allclose(kin.J @ dq, v, atol=1e-9 * np.abs(v).max())


@pytest.mark.parametrize("nmk", CASES, ids=str)
def test_injected_damping_per_mode(robots, nmk):
    """Gamma (H_bm dq_n = Gamma G_b dxi) as the pinv_sc docstring states it."""
    robot = robots[nmk]
    n, m, k = nmk
    b_b, lam = 3.0, 1e-3
    for xi, q in configurations(robot, 5):
        kin = robot.kinematics(xi, q)
        params = {"b_b": b_b, "lam": lam}
        G = {
            mode: injected_damping(quiet_setup(robot, "pinv_sc", {"mode": mode, **params}), kin)
            for mode in MODES
        }
        eye = np.eye(k)
        if nmk in SQUARE:
            det = kin.det_Jvs
            np.testing.assert_allclose(G["constant"], b_b * det * eye, rtol=1e-8, atol=1e-14)
            np.testing.assert_allclose(G["exact"], eye, atol=1e-8)
            np.testing.assert_allclose(G["damped"], det**2 / (det**2 + lam**2) * eye, atol=1e-8)
            np.testing.assert_allclose(G["proportional"], b_b * det**2 * eye, rtol=1e-8, atol=1e-14)
            continue
        P = np.eye(n) - np.linalg.pinv(kin.J) @ kin.J
        A = kin.H_bm @ P @ kin.H_bm.T
        np.testing.assert_allclose(G["constant"], b_b * A, rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(G["proportional"], b_b * A, rtol=1e-8, atol=1e-14)
        np.testing.assert_allclose(G["damped"], A @ np.linalg.inv(A + lam**2 * eye), atol=1e-8)
        if k < n - m:
            np.testing.assert_allclose(G["exact"], eye, atol=1e-8)
        else:  # partial: the orthogonal projector onto the range of H_bm P, rank n - m
            HP = kin.H_bm @ P
            np.testing.assert_allclose(G["exact"], HP @ np.linalg.pinv(HP), atol=1e-8)
            assert np.linalg.matrix_rank(G["exact"], tol=1e-6) == n - m


@pytest.mark.parametrize("nmk", [(7, 3, 1), (7, 3, 3), (7, 3, 5), (4, 2, 2), (4, 2, 3)], ids=str)
@pytest.mark.parametrize("mode", ["damped", "proportional", "exact"])
def test_sign_consistent_modes_inject_positive_semidefinite_damping(robots, nmk, mode):
    """The injected-damping matrix is symmetric with eigenvalues >= 0 on random configurations."""
    robot = robots[nmk]
    res = quiet_setup(robot, "pinv_sc", {"mode": mode, "b_b": 5.0, "lam": 1e-3})
    for xi, q in configurations(robot, 25, seed=11):
        kin = robot.kinematics(xi, q)
        G = injected_damping(res, kin)
        scale = max(np.abs(G).max(), 1e-300)
        np.testing.assert_allclose(G, G.T, atol=1e-8 * scale)
        assert np.linalg.eigvalsh(0.5 * (G + G.T)).min() >= -1e-9 * scale
        if mode != "proportional":
            assert np.linalg.eigvalsh(0.5 * (G + G.T)).max() <= 1.0 + 1e-8
        # and with a full gain matrix: H_bm dq_n = Gamma G_b dxi
        G_b = np.array([[12.0, 2.0, 1.0, 0.0, 0.5], [2.0, 9.0, 0.0, 1.0, 0.0]])
        G_b = (G_b.T @ G_b)[: robot.k, : robot.k] + np.eye(robot.k)
        dxi = np.linspace(-1e-3, 2e-3, robot.k)
        dq_n, _ = res.null_motion(kin, dxi, G_b)
        np.testing.assert_allclose(kin.H_bm @ dq_n, G @ G_b @ dxi, rtol=1e-7, atol=1e-12)


def test_constant_mode_follows_the_sign_of_det_Jvs_in_the_square_case(robots):
    """(4, 2, 2): Gamma = b_b det J_vs I, of both signs over the workspace (the paper's caveat)."""
    robot = robots[(4, 2, 2)]
    res = quiet_setup(robot, "pinv_sc", {"mode": "constant", "b_b": 3.0})
    signs = set()
    for xi, q in configurations(robot, 40):
        kin = robot.kinematics(xi, q)
        G = injected_damping(res, kin)
        np.testing.assert_allclose(G, 3.0 * kin.det_Jvs * np.eye(2), rtol=1e-8, atol=1e-14)
        signs.add(np.sign(kin.det_Jvs))
    assert signs == {-1.0, 1.0}


def test_adjugate_form_equals_cofactor_form_on_trep_r(robots):
    robot = robots[(3, 2, 1)]
    v, dxi = np.array([0.03, -0.02]), np.array([0.002])  # G_b = 10 I: gains()
    for mode in MODES:
        cof = quiet_setup(robot, "pinv_sc", {"mode": mode, "b_b": 3e3})
        adj = quiet_setup(robot, "pinv_sc", {"mode": mode, "b_b": 3e3})
        assert cof._cofactor
        adj._cofactor = False
        for xi, q in configurations(robot, 5):
            kin = robot.kinematics(xi, q)
            a, b = (solve(r, kin, v, dxi) for r in (cof, adj))
            np.testing.assert_allclose(a.dq, b.dq, rtol=1e-9, atol=1e-13)
            assert a.diagnostics["b_b"] == pytest.approx(b.diagnostics["b_b"])


def test_adjugate_apply_through_a_singular_matrix():
    rng = np.random.default_rng(2)
    A = rng.normal(size=(4, 4))
    A[3] = A[0] - 2.0 * A[1]  # singular: adj(A) has rank 1 and is not zero
    y = rng.normal(size=4)
    cof = np.array(
        [[(-1) ** (i + j) * np.linalg.det(np.delete(np.delete(A, j, 0), i, 1)) for j in range(4)]
         for i in range(4)]
    )  # fmt: skip
    np.testing.assert_allclose(adjugate_apply(A, y, 0.0), cof @ y, rtol=1e-9, atol=1e-12)
    B = A + 1e-3 * rng.normal(size=(4, 4))
    np.testing.assert_allclose(
        adjugate_apply(B, y), np.linalg.det(B) * np.linalg.solve(B, y), rtol=1e-9
    )


# --------------------------------------------------------------------- exact
@pytest.mark.parametrize("nmk", CASES, ids=str)
def test_exact_meets_both_constraints_or_the_least_squares_one(robots, nmk):
    """k <= n - m: both constraints, minimum norm; k > n - m: tracking, then least squares."""
    robot = robots[nmk]
    n, m, k = nmk
    res = quiet_setup(robot, "exact")
    rng = np.random.default_rng(9)
    for xi, q in configurations(robot, 5):
        kin = robot.kinematics(xi, q)
        v = rng.normal(scale=0.02, size=m)
        dxi = rng.normal(scale=1e-3, size=k)
        G_b = 10.0 * np.eye(k)
        w = G_b @ dxi
        dq = solve(res, kin, v, dxi).dq
        general = projector_form(kin.J, kin.H_bm, v, w)
        np.testing.assert_allclose(kin.J @ dq, v, atol=1e-9 * np.abs(v).max())
        if k <= n - m:
            np.testing.assert_allclose(kin.H_bm @ dq, w, rtol=1e-8, atol=1e-9 * np.abs(w).max())
            # the minimum-norm solution of J_vs dq = [v; w]
            J_vs = np.vstack((kin.J, kin.H_bm))
            np.testing.assert_allclose(dq, np.linalg.pinv(J_vs) @ np.r_[v, w], rtol=1e-7)
            np.testing.assert_allclose(general, dq, rtol=1e-7, atol=1e-12)
        if k == n - m:  # the projector form is J_vs^-1 [v; w]
            np.testing.assert_allclose(general, np.linalg.solve(J_vs, np.r_[v, w]), rtol=1e-8)
        if k > n - m:  # least squares in the null space: residual orthogonal to H_bm P
            P = np.eye(n) - np.linalg.pinv(kin.J) @ kin.J
            HP = kin.H_bm @ P
            resid = kin.H_bm @ dq - w
            np.testing.assert_allclose(HP.T @ resid, 0.0, atol=1e-10 * np.abs(w).max())
            assert np.linalg.norm(resid) > 1e-6 * np.linalg.norm(w)  # partial: not met
            N = np.linalg.svd(kin.J)[2][m:].T
            z = np.linalg.lstsq(kin.H_bm @ N, w - kin.H_bm @ np.linalg.pinv(kin.J) @ v)[0]
            np.testing.assert_allclose(dq, np.linalg.pinv(kin.J) @ v + N @ z, rtol=1e-7)


@pytest.mark.parametrize(
    "H",
    [
        [[1.0, 2.0, 0.0, 0.0]],  # k = 1 < n - m = 2, in the row space of J: H_bm P = 0
        [[1.0, 2.0, 0.0]],  # k = n - m = 1 (square J_vs)
        [[1.0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0], [0, 0, 0, 1.0, 0]],  # k = n - m = 3, rank 2
    ],
    ids=["k<n-m", "k=n-m", "k=n-m=3"],
)
def test_exact_singular_coupling_gives_non_finite(H):
    """Exactly at an algorithmic singularity (H_bm P H_bm^T singular) with k <= n - m the
    exact solution does not exist: non-finite, not a least-squares stand-in."""
    H = np.array(H)
    J = np.eye(H.shape[1])[:2]
    dq = projector_form(J, H, np.array([0.1, 0.0]), np.ones(H.shape[0]))
    assert not np.isfinite(dq).any()


def test_nullspace_projector_of_a_rank_deficient_J():
    """J J^T singular (a zero row): the fallback's projector, I - J^+ J."""
    J = np.array([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]])
    expect = np.eye(3) - np.outer([1.0, 1.0, 0.0], [1.0, 1.0, 0.0]) / 2.0
    np.testing.assert_allclose(nullspace_projector(J), expect, atol=1e-15)


def test_the_shared_identity_is_read_only():
    """``identity(n)`` is one cached array for every caller: none may write into it."""
    eye = identity(3)
    with pytest.raises(ValueError, match="read-only"):
        eye[0, 0] = 2.0
    np.testing.assert_array_equal(identity(3), np.eye(3))


def test_adjugate_apply_with_a_known_det_of_a_matrix_singular_to_lu():
    """A det given by the caller (e.g. from cofactors, nonzero by rounding) where the LU has
    an exact zero pivot: the SVD form, adj(A) y."""
    A = np.array([[1.0, 2.0], [2.0, 4.0]])
    y = np.array([0.3, -0.7])
    adj = np.array([[4.0, -2.0], [-2.0, 1.0]])
    np.testing.assert_allclose(adjugate_apply(A, y, 1e-18), adj @ y, atol=1e-14)


# ------------------------------------------------------------------------ qp
def test_qp_with_two_base_and_two_redundant_coordinates(robots):
    """(4, 2, 2): the QP's normal equations, and eq. (9) with dominant weights."""
    robot = robots[(4, 2, 2)]
    xi, q = next(configurations(robot, 1))
    kin = robot.kinematics(xi, q)
    v, dxi, G_b = np.array([0.005, -0.01]), np.array([5e-4, -1e-3]), 10.0 * np.eye(2)
    w = G_b @ dxi
    res = quiet_setup(robot, "qp", {"w_track": 1.0, "w_vs": 1.0, "epsilon": 1e-6,
                                    "suppression": "total"})  # fmt: skip
    J, H = kin.J, kin.H_bm
    A = J.T @ J + H.T @ H + 1e-6 * np.eye(4)
    expected = np.linalg.solve(A, J.T @ v + H.T @ w)
    assert np.abs(expected).max() < 1.0  # bounds inactive
    np.testing.assert_allclose(solve(res, kin, v, dxi).dq, expected, rtol=1e-7, atol=1e-10)
    heavy = quiet_setup(robot, "qp", {"tracking": "hard", "w_vs": 1e8, "epsilon": 1e-6,
                                      "suppression": "total"})  # fmt: skip
    out = solve(heavy, kin, v, dxi)
    assert out.diagnostics["qp_fallback"] == 0.0
    exact = np.linalg.solve(np.vstack((J, H)), np.r_[v, w])
    np.testing.assert_allclose(out.dq, exact, rtol=1e-5)


@pytest.mark.parametrize("nmk", [(5, 2, 2), (4, 2, 3)], ids=str)
def test_qp_with_dominant_weight_tends_to_the_projector_form(robots, nmk):
    robot = robots[nmk]
    xi, q = next(configurations(robot, 1))
    kin = robot.kinematics(xi, q)
    v = np.array([0.01, -0.02])
    dxi = np.linspace(1e-3, -1e-3, robot.k)
    G_b = 10.0 * np.eye(robot.k)
    # hard tracking, w_vs >> epsilon: eq. (7) by least squares, then the minimum norm
    params = {"tracking": "hard", "w_vs": 1e4, "epsilon": 1e-6, "suppression": "total"}
    out = solve(quiet_setup(robot, "qp", params), kin, v, dxi)
    assert out.diagnostics["qp_fallback"] == 0.0
    np.testing.assert_allclose(
        out.dq, projector_form(kin.J, kin.H_bm, v, G_b @ dxi), rtol=1e-4, atol=1e-9
    )


# ---------------------------------------------------------- refuse and warn
@pytest.fixture(scope="module")
def no_redundancy() -> Robot:
    """(2, 2, 2): a planar 2R arm with a planar task, on a two-coordinate base."""
    return make_robot(BASES[2], planar(2), ("x", "y"))


@pytest.mark.parametrize("name", ["pinv_sc", "exact"])
def test_no_redundancy_is_refused(no_redundancy, name):
    with pytest.raises(ResolverError, match=rf"{name}: .*no redundancy.*n = 2.*m = 2.*k = 2"):
        make_resolver(name).setup(no_redundancy, DT, gains(no_redundancy))


def test_qp_and_pinv_accept_no_redundancy(no_redundancy):
    with pytest.warns(PartialSuppressionWarning, match=r"qp: .*no redundancy.*n = 2.*m = 2.*k = 2"):
        make_resolver("qp").setup(no_redundancy, DT, gains(no_redundancy))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_resolver("qp", {"w_vs": 0.0}).setup(
            no_redundancy, DT, gains(no_redundancy)
        )  # no suppression asked
        make_resolver("pinv").setup(no_redundancy, DT, gains(no_redundancy))


@pytest.mark.parametrize("name", ["pinv_sc", "exact", "qp"])
@pytest.mark.parametrize("nmk", [(4, 2, 3), (7, 3, 5)], ids=str)
def test_partial_suppression_warns(robots, name, nmk):
    n, m, k = nmk
    match = (
        rf"{name}: vibration suppression can only be partial \(n = {n} arm joints, "
        rf"m = {m} task coordinates, k = {k} base coordinates\): the n - m = {n - m} "
        rf"redundant joint\(s\) act on at most {n - m} of the {k} base coordinates"
    )
    with pytest.warns(PartialSuppressionWarning, match=match):
        make_resolver(name).setup(robots[nmk], DT, gains(robots[nmk]))


@pytest.mark.parametrize("nmk", [(3, 2, 1), (4, 2, 2), (5, 2, 2), (7, 3, 1)], ids=str)
def test_full_suppression_does_not_warn(robots, nmk):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in ("pinv", "pinv_sc", "exact", "qp"):
            make_resolver(name).setup(robots[nmk], DT, gains(robots[nmk]))


# --------------------------------------------------------------- closed loop
def hold_run(robot: Robot, resolver, duration: float = 0.5):
    q0 = np.array([0.4, 1.1, -0.9, 0.7])
    xi0 = np.array([2e-3, -1.5e-3])
    p_d = robot.tip_position(np.zeros(robot.k), q0)
    exp = Experiment(
        robot, Hold(p_d, duration), resolver, 10.0, 40.0, q0, duration, Simulator(robot),
        xi0=xi0, start_tolerance=5e-3,
    )  # fmt: skip
    return simulate(exp)


def test_closed_loop_two_base_coordinates_damped_suppresses(robots):
    """(4, 2, 2): from an initial deflection, pinv_sc damped damps the base, pinv does not."""
    robot = robots[(4, 2, 2)]
    det0 = robot.kinematics(np.zeros(2), np.array([0.4, 1.1, -0.9, 0.7])).det_Jvs
    damped = make_resolver("pinv_sc", {"mode": "damped", "lam": 0.1 * abs(det0)})
    runs = {"pinv": hold_run(robot, make_resolver("pinv")), "pinv_sc": hold_run(robot, damped)}
    late = {}
    for name, tr in runs.items():
        assert tr.completed, (name, tr.reason)
        defl = np.linalg.norm(tr.dxi, axis=1)
        late[name] = float(np.sqrt(np.mean(defl[tr.t >= 0.3] ** 2)))
    assert late["pinv_sc"] < 0.2 * late["pinv"]
    assert late["pinv_sc"] < 0.2 * np.linalg.norm([2e-3, -1.5e-3])
    tr = runs["pinv_sc"]
    # the measure is recorded beside det J_vs, which it equals in absolute value here
    np.testing.assert_allclose(tr.as_measure, np.abs(tr.det_Jvs), rtol=1e-12)
    names = [name for name, _ in csv_columns(tr)]
    assert names[names.index("det_Jvs") + 1] == "as_measure"
    assert summarize(tr).min_as_measure == pytest.approx(np.min(np.abs(tr.det_Jvs)))


def test_measure_recorded_where_det_Jvs_does_not_exist(robots):
    robot = robots[(5, 2, 2)]
    q0 = np.array([0.4, 1.1, -0.9, 0.7, 0.3])
    p_d = robot.tip_position(np.zeros(2), q0)
    exp = Experiment(
        robot, Hold(p_d, 0.05), make_resolver("pinv_sc", {"mode": "damped"}), 10.0, 10.0, q0,
        0.05, Simulator(robot),
    )  # fmt: skip
    tr = simulate(exp)
    assert tr.completed and np.isnan(tr.det_Jvs).all()
    assert np.isfinite(tr.as_measure).all() and (tr.as_measure > 0).all()
    assert summarize(tr).min_as_measure == pytest.approx(tr.as_measure.min())
    cols = dict(csv_columns(tr))
    np.testing.assert_array_equal(cols["as_measure"], tr.as_measure)


# ------------------------------------------------ direction-wise suppression (form)
WEAK_YAW = (BASES[3], planar(5), ("x", "y"))  # (5, 2, 3): square J_vs, the yaw weakly coupled
Q_WEAK = np.array([0.4, 1.1, -0.9, 0.7, 0.5])


def gamma_and_motion(resolver, kin) -> np.ndarray:
    r"""The injected-damping matrix :math:`\Gamma` of ``resolver`` at ``kin``: the
    self-motion for each unit target :math:`G_b\Delta\xi = e_i` (with :math:`G_b = I`),
    times :math:`H_{bm}`."""
    k = kin.H_bm.shape[0]
    cols = [resolver.null_motion(kin, e, np.eye(k))[0] for e in np.eye(k)]
    return kin.H_bm @ np.column_stack(cols), np.column_stack(cols)


@pytest.mark.parametrize("nmk", SQUARE, ids=str)
def test_projector_form_injects_psd_damping_direction_by_direction(robots, nmk):
    robot = robots[nmk]
    lam = 1e-3
    res = make_resolver("pinv_sc", {"mode": "damped", "lam": lam, "form": "projector"})
    res.setup(robot, DT, gains(robot))
    for xi, q in configurations(robot, 5):
        kin = robot.kinematics(xi, q)
        Gamma, dq = gamma_and_motion(res, kin)
        np.testing.assert_allclose(kin.J @ dq, 0.0, atol=1e-12 * np.abs(dq).max())  # self-motion
        np.testing.assert_allclose(Gamma, Gamma.T, atol=1e-12)
        # eigenvalues sigma_i^2 / (sigma_i^2 + lam^2) of H_bm N, written from the SVD here
        _, s, _ = np.linalg.svd(kin.H_bm @ np.linalg.svd(kin.J)[2][robot.m :].T)
        expect = np.sort(s**2 / (s**2 + lam**2))
        np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(Gamma)), expect, atol=1e-10)
        assert np.linalg.eigvalsh(Gamma).min() >= -1e-12


def test_adjugate_form_scales_every_direction_by_one_factor():
    robot = make_robot(*WEAK_YAW)
    kin = robot.kinematics(np.zeros(3), Q_WEAK)
    lam = abs(kin.det_Jvs)
    res = make_resolver("pinv_sc", {"mode": "damped", "lam": lam, "form": "adjugate"})
    res.setup(robot, DT, gains(robot))
    Gamma, _ = gamma_and_motion(res, kin)
    np.testing.assert_allclose(Gamma, 0.5 * np.eye(3), atol=1e-9)  # det^2 / (det^2 + det^2)


def test_form_refused_where_it_cannot_apply(robots):
    with pytest.raises(ResolverError, match="form must be one of"):
        make_resolver("pinv_sc", {"form": "sideways"})
    res = make_resolver("pinv_sc", {"mode": "damped", "form": "adjugate"})
    with pytest.raises(ResolverError, match="form 'adjugate' needs a square J_vs"):
        res.setup(robots[(5, 2, 2)], DT, gains(robots[(5, 2, 2)]))


def test_direction_wise_form_damps_every_coupled_base_direction_where_the_scalar_does_not():
    """(5, 2, 3), yaw weakly coupled (singular values of H_bm N: 0.029, 0.020, 1.1e-4).
    Both forms give up the weak direction (lam ten times its coupling); the scalar form
    then damps none, the direction-wise form still damps x and y, each at least half as
    fast as eq. (7) met exactly (mode exact, Gamma = I)."""
    robot = make_robot(*WEAK_YAW)
    kin = robot.kinematics(np.zeros(3), Q_WEAK)
    s = np.linalg.svd(kin.H_bm @ np.linalg.svd(kin.J)[2][robot.m :].T, compute_uv=False)
    assert s.min() < 0.01 * s.max()
    p_d = robot.tip_position(np.zeros(3), Q_WEAK)

    def decay_rates(params):
        res = make_resolver("pinv_sc", params)
        exp = Experiment(
            robot, Hold(p_d, 1.2), res, 10.0, 10.0, Q_WEAK, 1.2, Simulator(robot),
            xi0=np.array([2e-3, -1.5e-3, 0.01]), start_tolerance=5e-3,
        )  # fmt: skip
        tr = simulate(exp)
        assert tr.completed, tr.reason
        d, t = tr.dxi[: tr.count], tr.t[: tr.count]

        def rms(a, b):
            return np.sqrt(np.mean(d[(t >= a) & (t < b)] ** 2, axis=0))

        return np.log(rms(0.2, 0.5) / rms(0.8, 1.1)) / 0.6  # envelope decay rate [1/s]

    exact = decay_rates({"mode": "exact"})
    directional = decay_rates({"mode": "damped", "lam": 10 * s.min(), "form": "projector"})
    scalar = decay_rates({"mode": "damped", "lam": 10 * abs(kin.det_Jvs), "form": "adjugate"})
    assert np.all(exact[:2] > 2.0)  # eq. (7) damps x and y
    assert np.all(directional[:2] >= 0.5 * exact[:2])
    assert np.all(scalar[:2] < 0.5 * exact[:2])


# ------------------------------------------------ posture in the redundancy left (n > m + k)
def test_posture_motion_leaves_tracking_and_suppression_alone(robots):
    robot = robots[(7, 3, 1)]
    res = quiet_setup(robot, "pinv_sc", {"mode": "damped", "lam": 1e-4, "posture_gain": 2.0})
    off = quiet_setup(robot, "pinv_sc", {"mode": "damped", "lam": 1e-4, "posture_gain": 0.0})
    v = np.array([0.02, -0.01, 0.03])
    for xi, q in configurations(robot, 5):
        kin = robot.kinematics(xi, q)
        dq_p = res.posture_motion(kin)
        assert np.linalg.norm(dq_p) > 0
        np.testing.assert_allclose(kin.J @ dq_p, 0.0, atol=1e-12 * np.abs(dq_p).max())
        np.testing.assert_allclose(kin.H_bm @ dq_p, 0.0, atol=1e-12 * np.abs(dq_p).max())
        np.testing.assert_allclose(
            res.solve(kin, v, None).dq - off.solve(kin, v, None).dq, dq_p, atol=1e-14
        )


@pytest.mark.parametrize("nmk", [c for c in CASES if c[0] <= c[1] + c[2]], ids=str)
def test_no_posture_motion_without_redundancy_left(robots, nmk):
    robot = robots[nmk]
    a = quiet_setup(robot, "pinv_sc", {"mode": "damped", "posture_gain": 5.0})
    b = quiet_setup(robot, "pinv_sc", {"mode": "damped", "posture_gain": 0.0})
    for xi, q in configurations(robot, 2):
        kin = robot.kinematics(xi, q)
        v = np.full(robot.m, 0.01)
        np.testing.assert_array_equal(a.solve(kin, v, None).dq, b.solve(kin, v, None).dq)


def test_posture_pulls_the_self_motion_towards_rest_in_closed_loop(robots):
    """(7, 3, 1) holding its tip: without the posture term the arm stays where it is; with
    it the weighted distance h = (q - q_r)^T W (q - q_r) / 2 falls, tip and base untouched."""
    robot = robots[(7, 3, 1)]
    q0 = np.array([0.3, 0.8, -0.4, 1.2, 0.5, -0.7, 0.2])
    half = 0.5 * (robot.q_max - robot.q_min)
    q_r = 0.5 * (robot.q_max + robot.q_min)  # the default rest: mid-range
    W = (1 / half**2) / np.mean(1 / half**2)

    def h_along(gain):
        res = make_resolver("pinv_sc", {"mode": "damped", "lam": 1e-4, "posture_gain": gain})
        p_d = robot.tip_position(np.zeros(1), q0)
        exp = Experiment(robot, Hold(p_d, 2.0), res, 10.0, 10.0, q0, 2.0, Simulator(robot))
        tr = simulate(exp)
        assert tr.completed
        e = tr.q[: tr.count : 200] - q_r
        assert np.linalg.norm(tr.e[: tr.count], axis=1).max() < 1e-4  # tracking kept
        assert np.abs(tr.dxi[: tr.count]).max() < 1e-5  # the base barely moved
        return 0.5 * np.einsum("ij,j,ij->i", e, W, e)

    still, pulled = h_along(0.0), h_along(2.0)
    np.testing.assert_allclose(still, still[0], rtol=1e-9)
    assert np.all(np.diff(pulled) < 0)
    # at the start dh/dt = -k_p |N^T W (q - q_r)|^2, N an orthonormal basis of the null
    # space of J_vs: the measured slope over the first 0.2 s is within the servo's lag of it
    kin = robot.kinematics(np.zeros(1), q0)
    N = np.linalg.svd(np.vstack((kin.J, kin.H_bm)))[2][robot.m + robot.k :].T
    rate = -2.0 * np.sum((N.T @ (W * (q0 - q_r))) ** 2)
    assert 0.95 < ((pulled[1] - pulled[0]) / 0.2) / rate < 1.02  # measured 0.999


def test_posture_leaves_a_continuous_joint_free():
    """A joint without position limits (continuous) has no mid-range: rest 0, weight 0, and
    no ``inf - inf`` is formed on the way (it warned on every run of such an arm)."""
    robot = SimpleNamespace(
        n=3, m=1, k=1, q_min=np.array([-1.0, -np.inf, 0.0]), q_max=np.array([1.0, np.inf, 2.0])
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        q_r, W = posture_terms(robot)
    np.testing.assert_array_equal(q_r, [0.0, 0.0, 1.0])
    assert W[1] == 0.0 and W[0] > 0.0 and W[2] > 0.0


@pytest.mark.parametrize(
    ("params", "words"),
    [
        ({"posture_gain": -1.0}, "posture_gain must be a number >= 0"),
        ({"rest": [0.0, 0.1]}, "rest: expected 7 finite joint values"),
    ],
)
def test_posture_parameters_refused(robots, params, words):
    with pytest.raises(ResolverError, match=words):
        quiet_setup(robots[(7, 3, 1)], "pinv_sc", params)


# ----------------------------------------------------- exact mode, edge cases
@pytest.mark.parametrize("nmk", [(4, 2, 2), (4, 2, 3), (5, 2, 2)], ids=str)
def test_exact_mode_from_a_string_built_at_run_time_is_the_literal_s(robots, nmk):
    """A recipe's mode is a string read from YAML, not the interned literal: the same
    arithmetic, bit for bit, in the adjugate (square, k = 2), least-squares (k > n - m)
    and projector (k < n - m) forms; and each meets its defining property."""
    robot = robots[nmk]
    xi, q = next(configurations(robot, 1))
    kin = robot.kinematics(xi, q)
    dxi = np.linspace(1e-3, -1e-3, robot.k)
    w = 10.0 * dxi
    built = quiet_setup(robot, "pinv_sc", {"mode": "".join(["ex", "act"]), "posture_gain": 0.0})
    literal = quiet_setup(robot, "pinv_sc", {"mode": "exact", "posture_gain": 0.0})
    dq_n = built.null_motion(kin, dxi, 10.0 * np.eye(robot.k))[0]
    np.testing.assert_array_equal(dq_n, literal.null_motion(kin, dxi, 10.0 * np.eye(robot.k))[0])
    np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-12)
    N = np.linalg.svd(kin.J)[2][kin.m :].T
    if robot.k > robot.n - robot.m:  # least squares: the closest momentum the null space has
        expected = N @ np.linalg.lstsq(kin.H_bm @ N, w, rcond=None)[0]
        np.testing.assert_allclose(dq_n, expected, rtol=1e-9, atol=1e-12)
    else:  # eq. (7) met exactly
        np.testing.assert_allclose(kin.H_bm @ dq_n, w, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("nmk", [(4, 2, 2), (5, 2, 2)], ids=str)
def test_exact_mode_at_an_exactly_singular_matrix_asks_for_infinite_speed(robots, nmk):
    """J_vs (square) or H_bm P H_bm^T (projector) exactly singular, here a base the arm
    does not couple to (H_bm = 0): the exact law has no answer and says so with an infinite
    command (the loop's divergence check ends the run), rather than raising from deep
    inside the step."""
    robot = robots[nmk]
    xi, q = next(configurations(robot, 1))
    kin = robot.kinematics(xi, q)
    H_bm = np.zeros_like(kin.H_bm)
    J_vs = np.vstack((kin.J, H_bm)) if kin.J_vs is not None else None
    kin = kin._replace(H_bm=H_bm, J_vs=J_vs, det_Jvs=0.0 if J_vs is not None else kin.det_Jvs)
    res = quiet_setup(robot, "pinv_sc", {"mode": "exact", "posture_gain": 0.0})
    dq_n = res.null_motion(kin, np.full(robot.k, 1e-3), np.eye(robot.k))[0]
    assert dq_n.shape == (robot.n,) and np.all(np.isinf(dq_n))


# ---------------------------------------------------------------- posture terms
def test_posture_rest_and_weights_from_the_joint_ranges():
    """q_r the middle of each range, W the inverse square half-range normalised to mean 1
    over the joints pulled; a joint without limits is not pulled (rest 0, weight 0) unless
    given a rest value.  Written out here from the ranges, unequal so that each factor
    counts."""
    lo = np.array([-1.0, -2.0, 0.0, -0.5, -np.inf])
    hi = np.array([1.0, 1.0, 2.0, 0.5, np.inf])
    arm = SimpleNamespace(n=5, m=2, k=2, q_min=lo, q_max=hi, arm_joints=tuple("abcde"))
    q_r, W = posture_terms(arm)
    np.testing.assert_array_equal(q_r, [0.0, -0.5, 1.0, 0.0, 0.0])
    w = np.array([1.0, 1.0 / 1.5**2, 1.0, 1.0 / 0.5**2, 0.0])
    np.testing.assert_allclose(W, w / w[:4].mean(), rtol=1e-15)
    q_r, W = posture_terms(arm, rest=[0.1, 0.2, 0.3, 0.4, 0.5])  # all given: e pulled too
    np.testing.assert_array_equal(q_r, [0.1, 0.2, 0.3, 0.4, 0.5])
    w[4] = 1.0
    np.testing.assert_allclose(W, w / w.mean(), rtol=1e-15)
    assert posture_terms(SimpleNamespace(**{**arm.__dict__, "n": 4})) is None  # n = m + k


def test_posture_motion_pulls_towards_the_rest_posture_in_the_null_space(robots):
    """dq_p = -k_p N N^T W (q - q_r), N an orthonormal null basis of [J; H_bm] (SVD here),
    on the 5-joint arm on an x-y base, rest away from q so that its sign counts."""
    robot = robots[(5, 2, 2)]
    xi, q = next(configurations(robot, 1))
    kin = robot.kinematics(xi, q)
    rest = (q + np.linspace(0.3, -0.2, robot.n)).tolist()
    res = quiet_setup(robot, "pinv_sc", {"posture_gain": 2.0, "rest": rest})
    _, W = posture_terms(robot, rest)
    N = np.linalg.svd(np.vstack((kin.J, kin.H_bm)))[2][robot.m + robot.k :].T
    expected = -2.0 * N @ (N.T @ (W * (q - np.array(rest))))
    np.testing.assert_allclose(res.posture_motion(kin), expected, rtol=1e-10, atol=1e-14)
    assert np.abs(expected).max() > 1e-3


def _word(text: str) -> str:
    """``text`` as a new string object, as a recipe's YAML gives it (not the interned
    literal of the code)."""
    return "".join(list(text))


def test_pinv_sc_words_from_a_recipe_compare_by_value(robots):
    """'adjugate' on a non-square J_vs is refused, and a relative lam reported, whatever
    string object spells them."""
    robot = robots[(5, 2, 2)]
    assert _word("adjugate") is not "adjugate"  # noqa: F632 - the point of the test
    res = PinvSC(form=_word("adjugate"))
    with pytest.raises(ResolverError, match="form 'adjugate' needs a square J_vs"):
        res.setup(robot, 1e-3, gains(robot))
    trep = robots[(3, 2, 1)]
    res = PinvSC(mode=_word("damped"), lam_rel=0.2)
    res.setup(trep, 1e-3, gains(trep))
    kin = trep.kinematics(np.array([0.002]), np.array([0.3, 1.2, -0.9]))
    res.solve(kin, np.zeros(2), Reference(0.0, np.zeros(2), np.zeros(2)))
    assert res.resolved() == {"lam": pytest.approx(0.2 * abs(kin.det_Jvs), rel=1e-12)}


def test_pinv_sc_relative_lam_needs_a_coupling():
    """lam_rel times a zero (or non-finite) coupling is no damping: refused, once."""
    for scale in (0.0, -0.0, float("nan"), float("inf")):
        res = PinvSC(lam_rel=0.2)
        with pytest.raises(ResolverError, match="algorithmic singularity"):
            res.lam_of(scale)
    res = PinvSC(lam_rel=0.2)
    assert res.lam_of(3e-4) == pytest.approx(6e-5, rel=1e-12)
    assert res.lam_of(1.0) == pytest.approx(6e-5, rel=1e-12)  # fixed at its first call


def test_pinv_sc_params_keep_a_posture_gain_other_than_one():
    assert "posture_gain" not in PinvSC().params()
    for k_p in (0.0, 0.5, 2.0):
        assert PinvSC(posture_gain=k_p).params()["posture_gain"] == k_p


def test_pinv_sc_reports_only_a_lam_it_chose(robots):
    """resolved() is {} for an absolute lam, and for a relative one before the run begins."""
    trep = robots[(3, 2, 1)]
    kin = trep.kinematics(np.array([0.002]), np.array([0.3, 1.2, -0.9]))
    ref = Reference(0.0, np.zeros(2), np.zeros(2))
    absolute, relative = PinvSC(lam=3e-5), PinvSC(lam_rel=0.2)
    for res in (absolute, relative):
        res.setup(trep, 1e-3, gains(trep))
        assert res.resolved() == {}
    for res in (absolute, relative):
        res.solve(kin, np.zeros(2), ref)
    assert absolute.resolved() == {} and set(relative.resolved()) == {"lam"}


def test_no_posture_term_without_redundancy_left(robots):
    """n <= m + k: tracking and suppression take every joint (n = m + k on TREP-R and
    the 4R on an x-y base; n < m + k under partial suppression)."""
    for nmk in ((3, 2, 1), (4, 2, 2), (4, 2, 3), (7, 3, 5)):
        assert posture_terms(robots[nmk]) is None, nmk
    assert posture_terms(robots[(5, 2, 2)]) is not None


def test_posture_weights_of_a_joint_with_no_range():
    """A joint whose limits coincide (or are missing) has no half-range to weight by: it
    is left out of the posture term (weight 0), the others weighted by 1/half² (mean 1)."""
    robot = SimpleNamespace(n=4, m=2, k=1, q_min=np.array([-1.0, 0.5, -2.0, -np.inf]),
                            q_max=np.array([1.0, 0.5, 2.0, np.inf]))  # fmt: skip
    q_r, W = posture_terms(robot)
    np.testing.assert_array_equal(q_r, [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(W, np.array([1.0, 0.0, 0.25, 0.0]) / 0.625, rtol=1e-15)
    assert np.all(np.isfinite(W))


@pytest.mark.parametrize("rest", [[0.1] * 6, [[0.1]] * 5, [0.1] * 4])
def test_posture_rest_of_the_wrong_shape_is_refused(robots, rest):
    with pytest.raises(ResolverError, match=r"rest: expected 5 finite joint values"):
        posture_terms(robots[(5, 2, 2)], rest)


def test_pinv_sc_params_name_a_form_other_than_auto():
    assert PinvSC(form="projector").params()["form"] == "projector"
    assert PinvSC(form="adjugate").params()["form"] == "adjugate"
    assert "form" not in PinvSC(form=_word("auto")).params()


def test_posture_weights_with_no_bounded_joint():
    """Every joint continuous and no rest given: nothing to pull towards, W = 0 (not the
    nan of a mean over no weights)."""
    robot = SimpleNamespace(n=4, m=2, k=1, q_min=np.full(4, -np.inf), q_max=np.full(4, np.inf))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no mean of an empty slice either
        q_r, W = posture_terms(robot)
    np.testing.assert_array_equal(W, np.zeros(4))
    np.testing.assert_array_equal(q_r, np.zeros(4))


def test_one_self_motion_for_two_base_coordinates_takes_the_projector_form():
    """n - m = 1 but k = 2 (a 3R on an x-y base): the cofactor form is for k = 1 only; the
    command is the projector form's, finite, in every mode."""
    robot = make_robot(BASES[2], planar(3), ("x", "y"))
    assert (robot.n, robot.m, robot.k) == (3, 2, 2)
    kin = robot.kinematics(np.array([0.002, -0.001]), np.array([0.4, 1.1, -0.8]))
    ref = Reference(0.0, np.zeros(2), np.zeros(2))
    for mode in ("damped", "constant", "proportional"):
        auto = quiet_setup(robot, "pinv_sc", {"mode": mode})
        proj = quiet_setup(robot, "pinv_sc", {"mode": mode, "form": "projector"})
        a = auto.solve(kin, np.array([0.03, -0.02]), ref).dq
        b = proj.solve(kin, np.array([0.03, -0.02]), ref).dq
        assert np.all(np.isfinite(a)), mode
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15, err_msg=mode)


@pytest.mark.parametrize("nmk", [(5, 2, 2), (4, 2, 3), (7, 3, 5)])
def test_pinv_sc_adjugate_form_needs_a_square_J_vs(robots, nmk):
    """k < n - m (a wide J_vs) and k > n - m (partial suppression, a tall one) alike."""
    res = PinvSC(form="adjugate")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PartialSuppressionWarning)
        with pytest.raises(ResolverError, match="form 'adjugate' needs a square J_vs"):
            res.setup(robots[nmk], 1e-3, gains(robots[nmk]))
