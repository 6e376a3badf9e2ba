"""Tests of the redundancy resolvers and their registry (trep_pin.resolvers)."""

from __future__ import annotations

import dataclasses
import inspect
import math
import sys
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import TREP_R_URDF

from trep_pin.exceptions import ResolverError
from trep_pin.paths import Reference
from trep_pin.resolvers import (
    QP,
    Exact,
    Gains,
    PartialSuppressionWarning,
    PinvSC,
    Resolution,
    Resolver,
    available_resolvers,
    check_redundancy,
    inspect_resolver,
    is_user_code,
    make_resolver,
    register_resolver,
    resolver_class,
)
from trep_pin.resolvers.forms import null_basis
from trep_pin.resolvers.pseudoinverse import MODES, nullspace_projector, pinv_apply
from trep_pin.robot import Robot
from trep_pin.task import Task

DT = 1e-3
#: Regular configurations (far from kinematic and algorithmic singularities),
#: one with det J_vs > 0 and one with det J_vs < 0.
Q_POS = np.array([0.3, 1.2, -0.9])
Q_NEG = np.array([0.5, -1.0, 1.2])
V_REF = np.array([0.03, -0.02])  # [m/s]
DXI = np.array([0.002])  # [m]
G_B = np.array([[10.0]])  # [N s/m]
G_DXI = float((G_B @ DXI)[0])  # target of eq. (7) [N s]
GAINS = Gains(np.eye(2), G_B)
REF = Reference(0.0, np.zeros(2), V_REF)  # the reference of a step (the built-ins ignore it)

#: Registered resolvers at collection time (the built-ins), with the
#: parameters each case uses; pinv_sc in all of its modes.
CASES = []
for _name in available_resolvers():
    if _name == "pinv_sc":
        CASES += [(_name, {"mode": mode}) for mode in MODES]
    elif _name == "qp":  # a small regulariser, so that it tracks to TRACK_RTOL
        CASES += [(_name, {}), (_name, {"w_vs": 1.0, "epsilon": 1e-6, "suppression": "total"}),
                  (_name, {"w_vs": 1e-3, "epsilon": 1e-6})]  # fmt: skip
    else:
        CASES.append((_name, {}))
#: Tracking tolerance (relative) for resolvers that trade tracking for other
#: objectives; the others must track to rounding.
TRACK_RTOL = {"qp": 1e-3}


def case_id(case):
    name, params = case
    return name + "".join(f"-{v}" for v in params.values())


@pytest.fixture(scope="module")
def robot():
    return Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y")))


@pytest.fixture(scope="module")
def kin(robot):
    return robot.kinematics(DXI, Q_POS)


def setup(robot, spec, params=None):
    res = make_resolver(spec, params)
    res.setup(robot, DT, Gains(np.eye(robot.m), G_B))
    return res


# -------------------------------------------------------------- all resolvers


def test_builtins_registered():
    assert {"exact", "pinv", "pinv_sc", "qp"} <= set(available_resolvers())


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_every_resolver_tracks(case, robot, kin):
    name, params = case
    res = setup(robot, name, params)
    assert res.name == name
    out = res.solve(kin, V_REF, REF)
    assert isinstance(out, Resolution)
    dq = np.asarray(out.dq)
    assert dq.shape == (robot.n,) and np.isfinite(dq).all()
    rtol = TRACK_RTOL.get(name, 1e-10)
    np.testing.assert_allclose(kin.J @ dq, V_REF, rtol=rtol, atol=1e-3 * rtol)
    assert all(np.isscalar(v) for v in out.diagnostics.values())


@pytest.mark.parametrize("case", CASES, ids=case_id)
def test_every_resolver_repr_and_params_round_trip(case):
    name, params = case
    res = make_resolver(name, params)
    for key, val in params.items():
        assert f"{key}={val!r}" in repr(res)
    again = make_resolver(name, res.params())
    assert repr(again) == repr(res)
    assert type(again) is resolver_class(name)


# ---------------------------------------------------------------------- exact


def test_exact_meets_both_constraints(robot):
    for q in (Q_POS, Q_NEG):
        kin = robot.kinematics(DXI, q)
        dq = setup(robot, "exact").solve(kin, V_REF, REF).dq
        np.testing.assert_allclose(kin.J_vs @ dq, np.concatenate([V_REF, G_B @ DXI]), atol=1e-12)
        np.testing.assert_allclose(
            dq, np.linalg.solve(np.vstack([kin.J, kin.H_bm]), np.r_[V_REF, G_B @ DXI]), rtol=1e-10
        )


def test_exact_singular_J_vs_gives_non_finite(robot):
    kin = robot.kinematics(DXI, Q_POS)
    singular = kin._replace(J_vs=np.zeros((3, 3)))
    exact = Exact()
    exact.setup(robot, DT, GAINS)
    dq = exact.solve(singular, V_REF, REF).dq
    assert not np.isfinite(dq).any()


def test_exact_refuses_a_task_with_no_redundancy_left():
    robot3 = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y", "rz")))
    assert (robot3.n, robot3.m, robot3.k) == (3, 3, 1)
    with pytest.raises(ResolverError, match=r"must be square.*n = 3.*m = 3.*k = 1"):
        make_resolver("exact").setup(robot3, DT, GAINS)


def test_exact_accepts_a_wide_J_vs():
    """m = 1, n = 3, k = 1: the projector form, both constraints met, minimum norm."""
    robot1 = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x",)))
    kin = robot1.kinematics(DXI, Q_POS)
    assert kin.J_vs is None
    dq = setup(robot1, "exact").solve(kin, V_REF[:1], REF).dq
    J_vs = np.vstack([kin.J, kin.H_bm])
    np.testing.assert_allclose(J_vs @ dq, np.r_[V_REF[:1], G_B @ DXI], atol=1e-12)
    np.testing.assert_allclose(dq, np.linalg.pinv(J_vs) @ np.r_[V_REF[:1], G_B @ DXI], rtol=1e-8)


# ----------------------------------------------------------------------- pinv


def test_pinv_equals_numpy(robot):
    for q in (Q_POS, Q_NEG):
        kin = robot.kinematics(DXI, q)
        dq = setup(robot, "pinv").solve(kin, V_REF, REF).dq
        np.testing.assert_allclose(dq, np.linalg.pinv(kin.J) @ V_REF, rtol=1e-10, atol=1e-14)


def test_pinv_apply_at_kinematic_singularity():
    J = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])  # rank 1: J J^T singular
    v = np.array([0.1, 0.2])
    np.testing.assert_allclose(pinv_apply(J, v), np.linalg.pinv(J) @ v, atol=1e-12)


def test_nullspace_projector(rng):
    J = rng.normal(size=(2, 4))
    P = nullspace_projector(J)
    np.testing.assert_allclose(J @ P, 0.0, atol=1e-12)
    np.testing.assert_allclose(P @ P, P, atol=1e-12)
    np.testing.assert_allclose(P, P.T, atol=1e-12)
    assert np.trace(P) == pytest.approx(2.0)


# -------------------------------------------------------------------- pinv_sc


def null_part(robot, kin, params):
    res = setup(robot, "pinv_sc", params)
    out = res.solve(kin, V_REF, REF)
    return out.dq - np.linalg.pinv(kin.J) @ V_REF, out, res


@pytest.mark.parametrize("q", [Q_POS, Q_NEG], ids=["det>0", "det<0"])
def test_pinv_sc_constant_mode(robot, q):
    kin = robot.kinematics(DXI, q)
    b_b = 3.0e3
    dq_n, out, _ = null_part(robot, kin, {"mode": "constant", "b_b": b_b})
    g_dxi = G_DXI
    np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-12)
    assert kin.H_bm[0] @ dq_n == pytest.approx(b_b * kin.det_Jvs * g_dxi, rel=1e-8)
    # the injected damping follows the sign of det J_vs (the paper's caveat)
    assert np.sign(kin.H_bm[0] @ dq_n) == np.sign(kin.det_Jvs) * np.sign(g_dxi)
    assert out.diagnostics["b_b"] == b_b


@pytest.mark.parametrize("q", [Q_POS, Q_NEG], ids=["det>0", "det<0"])
def test_pinv_sc_exact_mode(robot, q):
    kin = robot.kinematics(DXI, q)
    dq_n, out, _ = null_part(robot, kin, {"mode": "exact"})
    np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-12)
    assert kin.H_bm[0] @ dq_n == pytest.approx(G_DXI, rel=1e-9)
    assert out.diagnostics["b_b"] == pytest.approx(1.0 / kin.det_Jvs)
    # eq. (22): only the null-space part meets eq. (19); the tracking part
    # J^+ v_ref adds its own coupling momentum H_bm J^+ v_ref
    J_pinv_v = np.linalg.pinv(kin.J) @ V_REF
    assert kin.H_bm[0] @ out.dq == pytest.approx(kin.H_bm[0] @ J_pinv_v + G_DXI, rel=1e-9)


@pytest.mark.parametrize("q", [Q_POS, Q_NEG], ids=["det>0", "det<0"])
@pytest.mark.parametrize("lam", [1e-5, 3e-4])
def test_pinv_sc_damped_mode(robot, q, lam):
    kin = robot.kinematics(DXI, q)
    dq_n, _, _ = null_part(robot, kin, {"mode": "damped", "lam": lam})
    g_dxi = G_DXI
    det = kin.det_Jvs
    np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-12)
    injected = kin.H_bm[0] @ dq_n / g_dxi  # as a fraction of the target g_b
    assert injected == pytest.approx(det**2 / (det**2 + lam**2), rel=1e-8)
    assert 0.0 <= injected <= 1.0


@pytest.mark.parametrize("q", [Q_POS, Q_NEG], ids=["det>0", "det<0"])
def test_pinv_sc_proportional_mode(robot, q):
    kin = robot.kinematics(DXI, q)
    c = 2.0e7
    dq_n, _, _ = null_part(robot, kin, {"mode": "proportional", "b_b": c})
    g_dxi = G_DXI
    np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-12)
    injected = kin.H_bm[0] @ dq_n / g_dxi
    assert injected == pytest.approx(c * kin.det_Jvs**2, rel=1e-8)
    assert injected > 0.0


@pytest.mark.parametrize("q", [Q_POS, Q_NEG], ids=["det>0", "det<0"])
def test_pinv_sc_projector_path_agrees_with_cofactor_path(robot, q):
    kin = robot.kinematics(DXI, q)
    cof = setup(robot, "pinv_sc", {"mode": "exact"})
    assert cof._cofactor
    gen = setup(robot, "pinv_sc", {"mode": "exact"})
    gen._cofactor = False
    a = cof.solve(kin, V_REF, REF).dq
    b = gen.solve(kin, V_REF, REF).dq
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("mode", MODES)
def test_pinv_sc_general_path_two_redundant_joints(mode):
    """m = 1, n = 3: the projector form; the null motion stays in N(J)."""
    robot1 = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x",)))
    kin = robot1.kinematics(DXI, Q_POS)
    res = setup(robot1, "pinv_sc", {"mode": mode})
    assert not res._cofactor
    v = V_REF[:1]
    dq = res.solve(kin, v, REF).dq
    # n - m - k = 1: the posture term (on by default) acts in the redundancy left
    dq_p = res.posture_motion(kin)
    assert np.linalg.norm(dq_p) > 0 and abs(kin.H_bm[0] @ dq_p) < 1e-12 * np.abs(dq_p).max()
    dq_n = dq - np.linalg.pinv(kin.J) @ v - dq_p
    np.testing.assert_allclose(kin.J @ dq, v, atol=1e-12)
    np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-12)
    w = G_DXI
    P = np.eye(3) - np.linalg.pinv(kin.J) @ kin.J
    PH = P @ kin.H_bm[0]
    S = kin.H_bm[0] @ PH
    expected = {
        "constant": res.b_b * PH * w,
        "proportional": res.b_b * PH * w,
        "exact": PH * w / S,
        "damped": PH * w / (S + (0.2 * np.sqrt(S)) ** 2),  # lam_rel 0.2 of |H_bm N|
    }[mode]
    np.testing.assert_allclose(dq_n, expected, rtol=1e-8, atol=1e-14)
    if mode == "exact":
        assert kin.H_bm[0] @ dq_n == pytest.approx(w, rel=1e-9)


def test_pinv_sc_zero_deflection_is_pinv(robot, kin):
    for mode in MODES:
        dq = (
            setup(robot, "pinv_sc", {"mode": mode})
            .solve(kin._replace(dxi=np.zeros(1)), V_REF, REF)
            .dq
        )
        np.testing.assert_allclose(dq, np.linalg.pinv(kin.J) @ V_REF, atol=1e-14)


def test_pinv_sc_refuses_no_redundancy():
    robot3 = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y", "rz")))
    with pytest.raises(ResolverError, match=r"no redundancy.*n = 3.*m = 3"):
        make_resolver("pinv_sc").setup(robot3, DT, GAINS)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"mode": "wild"}, r"mode must be one of \['constant', 'exact', 'damped'"),
        ({"mode": "damped", "lam": 0.0}, "lam must be positive"),
        ({"b_b": float("inf")}, "b_b must be a finite number"),
    ],
)
def test_pinv_sc_bad_parameters(params, message):
    with pytest.raises(ResolverError, match=message):
        make_resolver("pinv_sc", params)


# ------------------------------------------------------------------------- qp


def qp_unconstrained(kin, v_ref, w_track, w_vs, eps, added=False):
    """Minimiser of the QP objective without bounds (normal equations); the momentum
    target G_b dxi, plus the tracking motion's own H_bm J^+ v_ref when ``added``."""
    J, H = kin.J, kin.H_bm
    w = G_B @ kin.dxi + (H @ np.linalg.pinv(J) @ v_ref if added else 0.0)
    A = w_track * J.T @ J + w_vs * H.T @ H + eps * np.eye(J.shape[1])
    return np.linalg.solve(A, w_track * J.T @ v_ref + w_vs * H.T @ w)


@pytest.mark.parametrize("suppression", ["total", "added"])
@pytest.mark.parametrize("weights", [(1.0, 1.0), (1.0, 1e-6), (1.0, 50.0), (2.0, None)])
def test_qp_matches_normal_equations_when_bounds_inactive(robot, kin, weights, suppression):
    """``epsilon`` at its relative default, 1e-5 w_t sigma_max(J)^2; ``w_vs`` absolute or
    (None) at its default epsilon / (0.2 sigma_max(H_bm N))^2, N a null basis of J."""
    w_track, w_vs = weights
    params = {"w_track": w_track, "suppression": suppression}
    res = setup(robot, "qp", params if w_vs is None else {**params, "w_vs": w_vs})
    dq = res.solve(kin, V_REF, REF).dq
    eps = 1e-5 * w_track * np.linalg.svd(kin.J, compute_uv=False)[0] ** 2
    if w_vs is None:
        N = np.linalg.svd(kin.J)[2][kin.m :].T  # orthonormal null basis of J, from its SVD
        w_vs = eps / (0.2 * np.linalg.svd(kin.H_bm @ N, compute_uv=False)[0]) ** 2
        assert res.resolved() == pytest.approx({"w_vs": w_vs, "epsilon": eps}, rel=1e-12)
    expected = qp_unconstrained(kin, V_REF, w_track, w_vs, eps, suppression == "added")
    lb, ub = res.bounds(kin.q)
    assert np.all(lb < expected) and np.all(expected < ub)  # no bound active
    np.testing.assert_allclose(dq, expected, rtol=1e-7, atol=1e-10)


def test_qp_respects_velocity_limits(robot, kin):
    res = setup(robot, "qp", {"w_vs": 1e-6})
    v_big = np.array([5.0, -4.0])
    assert np.abs(np.linalg.pinv(kin.J) @ v_big).max() > 6.0  # unconstrained would exceed
    dq = res.solve(kin, v_big, REF).dq
    assert np.all(np.abs(dq) <= robot.dq_max + 1e-9)
    assert np.isclose(np.abs(dq), robot.dq_max, atol=1e-9).any()  # a bound is active
    res_half = setup(robot, "qp", {"w_vs": 1e-6, "velocity_scale": 0.5})
    dq_half = res_half.solve(kin, v_big, REF).dq
    assert np.all(np.abs(dq_half) <= 0.5 * robot.dq_max + 1e-9)


def test_qp_respects_position_limits(robot):
    q = np.array([0.3, 1.2, robot.q_max[2] - 1e-3])
    kin = robot.kinematics(DXI, q)
    res = setup(robot, "qp", {"w_vs": 1e-6, "limit_horizon": 0.05})
    # the shared bounds approach the limit less the guard's margin (5e-4 rad): 0.01 rad/s
    ub3 = (robot.q_max[2] - 5e-4 - q[2]) / 0.05
    # a task velocity whose pseudoinverse solution drives joint 3 up fast
    v = kin.J @ np.array([0.0, 0.0, 1.0])
    assert (np.linalg.pinv(kin.J) @ v)[2] > 10 * ub3
    dq = res.solve(kin, v, REF).dq
    assert dq[2] <= ub3 + 1e-9
    lb, ub = res.bounds(q)
    assert ub[2] == pytest.approx(ub3)
    assert np.all(dq >= lb - 1e-9) and np.all(dq <= ub + 1e-9)


def test_qp_hard_tracking(robot, kin):
    res = setup(robot, "qp", {"tracking": "hard", "w_vs": 1.0, "epsilon": 1e-6,
                              "suppression": "total"})  # fmt: skip
    out = res.solve(kin, V_REF, REF)
    np.testing.assert_allclose(kin.J @ out.dq, V_REF, atol=1e-12)
    assert out.diagnostics["qp_fallback"] == 0.0
    # the equality-constrained minimiser, from its KKT system
    J, H, n = kin.J, kin.H_bm, robot.n
    P = res.w_vs * H.T @ H + res.epsilon * np.eye(n)
    kkt = np.block([[P, J.T], [J, np.zeros((2, 2))]])
    rhs = np.r_[res.w_vs * H.T @ (G_B @ DXI), V_REF]
    np.testing.assert_allclose(out.dq, np.linalg.solve(kkt, rhs)[:n], rtol=1e-8, atol=1e-12)
    # with a dominant vibration weight it approaches eq. (9), both constraints met
    heavy = setup(robot, "qp", {"tracking": "hard", "w_vs": 1e6, "epsilon": 1e-6,
                                "suppression": "total"})  # fmt: skip
    heavy = heavy.solve(kin, V_REF, REF)
    np.testing.assert_allclose(
        heavy.dq, np.linalg.solve(kin.J_vs, np.r_[V_REF, G_B @ DXI]), rtol=1e-6
    )
    # infeasible under the velocity bounds: falls back to the weighted form
    out_big = res.solve(kin, np.array([50.0, 50.0]), REF)
    assert out_big.diagnostics["qp_fallback"] == 1.0
    assert np.all(np.abs(out_big.dq) <= robot.dq_max + 1e-9)


@pytest.mark.parametrize("tracking", ["hard", "soft"])
@pytest.mark.parametrize("task_axes", [("x", "y"), ("x",)])
def test_qp_added_momentum_is_pinv_sc_s_damped_projector_form(tracking, task_axes):
    """The target ``added`` with tracking met: the self-motion of ``pinv_sc``'s damped
    projector form, lambda^2 = epsilon / w_vs (docs/method.md, section 3.12); at the
    defaults both take lambda = 0.2 sigma_max(H_bm N) at the start."""
    robot = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", task_axes))
    kin = robot.kinematics(DXI, Q_POS)
    v = V_REF[: len(task_axes)]
    sc = setup(robot, "pinv_sc", {"mode": "damped", "form": "projector", "posture_gain": 0.0})
    expected = sc.solve(kin, v, REF).dq
    lam = sc.resolved()["lam"]
    N = np.linalg.svd(kin.J)[2][kin.m :].T
    assert lam == pytest.approx(0.2 * np.linalg.norm(kin.H_bm @ N, 2), rel=1e-12)
    qp = setup(robot, "qp", {"tracking": tracking})
    w_vs, eps = qp.weights(kin)
    assert eps / w_vs == pytest.approx(lam**2, rel=1e-12)
    dq = qp.solve(kin, v, REF).dq
    # hard: exactly; soft: tracking traded by the DLS damping epsilon (1e-5 s_J^2) only
    rtol = 1e-9 if tracking == "hard" else 1e-3
    np.testing.assert_allclose(dq, expected, rtol=rtol, atol=rtol * np.abs(expected).max())
    # the total target differs: it also cancels the tracking motion's own momentum
    total = setup(robot, "qp", {"tracking": tracking, "suppression": "total"})
    assert np.abs(total.solve(kin, v, REF).dq - expected).max() > 1e-3 * np.abs(expected).max()


def test_qp_weights_at_their_bounds_are_taken():
    """The smallest relative regulariser, 1e-15, and weights whose largest over epsilon is
    just within 1e15 (w_vs 0 counts as nothing) are accepted."""
    assert QP(epsilon_rel=1e-15).epsilon_rel == 1e-15
    assert QP(w_track=1e-3, w_vs=0.0, epsilon=1e-17).epsilon == 1e-17


def test_qp_suppression_from_a_string_built_at_run_time_is_the_literal_s(robot, kin):
    """A recipe's ``suppression`` is a string read from YAML, not the interned literal."""
    for value in ("added", "total"):
        built = setup(robot, "qp", {"suppression": "".join(list(value))})
        literal = setup(robot, "qp", {"suppression": value})
        np.testing.assert_array_equal(built.solve(kin, V_REF, REF).dq,
                                      literal.solve(kin, V_REF, REF).dq)  # fmt: skip


def test_qp_relative_weights_near_an_algorithmic_singularity_are_refused_at_the_start(robot, kin):
    """H_bm all but in the row space of J: the self-motion barely moves the base, so
    w_vs = epsilon / lambda^2 would swamp epsilon in the Hessian; refused with the reason."""
    n_b = kin.n_b / np.linalg.norm(kin.n_b)
    H = kin.J[:1] + 1e-9 * n_b  # coupling to the self-motion 1e-9
    res = setup(robot, "qp")
    with pytest.raises(ResolverError, match="near an algorithmic singularity.*give w_vs"):
        res.solve(kin._replace(H_bm=H), V_REF, REF)


def _start_ratio(kin, w_track, w_vs, epsilon):
    """max(w_t s_J^2, w_vs s_H^2) / epsilon of the QP's start check, from the SVDs."""
    s_J = np.linalg.svd(kin.J, compute_uv=False)[0]
    s_H = np.linalg.svd(kin.H_bm, compute_uv=False)[0]
    return max(w_track * s_J**2, w_vs * s_H**2) / epsilon


def _relative_weights(kin):
    """The default relative weights at ``kin``: epsilon = 1e-5 s_J^2, w_vs = epsilon / lam^2
    with lam = 0.2 sigma_max(H_bm N)."""
    eps = 1e-5 * np.linalg.svd(kin.J, compute_uv=False)[0] ** 2
    N = np.linalg.svd(kin.J)[2][kin.m :].T
    return eps / (0.2 * np.linalg.norm(kin.H_bm @ N, 2)) ** 2, eps


def _coupled(kin, c):
    """kin with H_bm = 10 (J's first row, unit) + c (the self-motion, unit): s_H^2 = 100 + c^2
    and sigma_max(H_bm N) = |c|."""
    u = kin.J[0] / np.linalg.norm(kin.J[0])
    n_b = kin.n_b / np.linalg.norm(kin.n_b)
    return kin._replace(H_bm=(10.0 * u + c * n_b)[None, :])


@pytest.mark.parametrize("side", [2.0, 0.5])
def test_qp_relative_weights_are_checked_as_the_hessian_terms_at_the_start(robot, kin, side):
    """Both weights relative: w_vs s_H^2 / epsilon = s_H^2 / (lam_rel s_0)^2, refused above
    1e15 with its value, taken below it (H_bm set so that the ratio is ``side`` 1e15)."""
    c = math.sqrt(100.0 / (0.04 * side * 1e15))  # s_H^2 / (0.2 c)^2 = side * 1e15 (c^2 << 100)
    k = _coupled(kin, c)
    res = setup(robot, "qp")
    if side > 1.0:
        with pytest.raises(ResolverError, match="near an algorithmic singularity") as err:
            res.solve(k, V_REF, REF)
        w_vs, eps = _relative_weights(k)
        assert f"got {_start_ratio(k, 1.0, w_vs, eps):.3g};" in str(err.value)
        assert f"got {side * 1e15:.3g};" in str(err.value)
    else:
        assert np.all(np.isfinite(res.solve(k, V_REF, REF).dq))


@pytest.mark.parametrize("side", [2.0, 0.5])
def test_qp_absolute_epsilon_is_checked_against_the_tracking_term_at_its_scale(robot, kin, side):
    """epsilon given (w_t / epsilon = 1e15 exactly: taken when built), w_vs relative: at the
    start w_t s_J^2 / epsilon decides, J scaled so that it is ``side`` 1e15."""
    s_J = np.linalg.svd(kin.J, compute_uv=False)[0]
    k = kin._replace(J=kin.J * math.sqrt(side) / s_J)
    res = setup(robot, "qp", {"w_track": 4.0, "epsilon": 4e-15})
    if side > 1.0:
        with pytest.raises(ResolverError, match="max\\(w_t s_J\\^2, w_vs s_H\\^2\\)") as err:
            res.solve(k, V_REF, REF)
        assert f"got {side * 1e15:.3g};" in str(err.value)
    else:
        res.solve(k, V_REF, REF)


def test_qp_absolute_w_vs_is_checked_at_its_scale_against_a_relative_epsilon(robot, kin):
    """w_vs given, epsilon relative: w_vs s_H^2 / epsilon, not w_vs / epsilon (10x less
    here, within the bound)."""
    k = _coupled(kin, 1.0)  # s_H^2 = 101
    _, eps = _relative_weights(k)
    w_vs = 0.02e15 * eps  # w_vs / eps = 2e13; w_vs s_H^2 / eps = 2.02e15
    res = setup(robot, "qp", {"w_vs": w_vs})
    with pytest.raises(ResolverError, match="near an algorithmic singularity") as err:
        res.solve(k, V_REF, REF)
    assert f"got {_start_ratio(k, 1.0, w_vs, eps):.3g};" in str(err.value)


def test_qp_with_j_zero_at_the_start_asks_for_an_absolute_epsilon(robot, kin):
    res = setup(robot, "qp")
    with pytest.raises(ResolverError, match="J is zero at the start.*give epsilon"):
        res.solve(kin._replace(J=np.zeros_like(kin.J)), V_REF, REF)


def test_qp_relative_w_vs_at_a_start_whose_self_motion_moves_no_base_is_refused(robot, kin):
    """A self-motion that moves no base (H_bm N = 0): lam_rel times a zero coupling. The QP
    took w_vs = 0 there, so the whole run went without suppression, silently, where pinv_sc
    refuses the same start; it now refuses too, and takes an absolute w_vs. H_bm in J's
    row space (H_bm N of rounding size) is refused as near one, both as parameters; an
    H_bm of zero as no coupling at all (:func:`~trep_pin.resolvers.scales.check_coupled`)."""
    k = kin._replace(H_bm=np.zeros_like(kin.H_bm))
    with pytest.raises(ResolverError, match="no motion of the arm moves base .*give w_vs") as err:
        setup(robot, "qp").solve(k, V_REF, REF)
    assert err.value.field == "params"
    assert np.all(np.isfinite(setup(robot, "qp", {"w_vs": 1e-3}).solve(k, V_REF, REF).dq))
    near = _coupled(kin, 0.0)
    assert 0.0 < np.linalg.norm(near.H_bm @ null_basis(near.J)) < 1e-12
    with pytest.raises(ResolverError, match="near an algorithmic singularity") as err:
        setup(robot, "qp").solve(near, V_REF, REF)
    assert err.value.field == "params"  # the recipe's resolver.params, not resolver.name


def test_qp_defaults_on_an_arm_without_redundancy_weigh_no_momentum():
    """n = m (TREP-R with x, y, rz): no self-motion to couple, so the relative w_vs is 0 and
    the QP is damped least-squares tracking, epsilon = 1e-5 sigma_max(J)^2."""
    robot3 = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y", "rz")))
    kin = robot3.kinematics(DXI, Q_POS)
    with pytest.warns(UserWarning, match="no redundancy"):
        res = setup(robot3, "qp")
    v = np.array([0.03, -0.02, 0.1])
    dq = res.solve(kin, v, REF).dq
    eps = 1e-5 * np.linalg.svd(kin.J, compute_uv=False)[0] ** 2
    assert res.resolved() == pytest.approx({"w_vs": 0.0, "epsilon": eps}, rel=1e-12)
    np.testing.assert_allclose(dq, np.linalg.solve(kin.J.T @ kin.J + eps * np.eye(3), kin.J.T @ v),
                               rtol=1e-9)  # fmt: skip


def test_qp_vibration_term_alone(robot, kin):
    res = setup(robot, "qp", {"w_track": 0.0, "w_vs": 1e4, "epsilon": 1e-6, "suppression": "total"})
    dq = res.solve(kin, V_REF, REF).dq
    assert kin.H_bm[0] @ dq == pytest.approx(G_DXI, rel=1e-6)
    # and it is the minimum-norm such motion: along H_bm^T
    np.testing.assert_allclose(np.cross(dq, kin.H_bm[0]), 0.0, atol=1e-9)


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ({"tracking": "firm"}, "tracking must be 'soft' or 'hard'"),
        ({"w_vs": -1.0}, "w_vs must be >= 0"),
        ({"epsilon": 0.0}, "epsilon must be > 0"),
        ({"limit_horizon": 0.0}, "limit_horizon must be > 0"),
        ({"velocity_scale": 1.5}, r"velocity_scale must be in \(0, 1\]"),
        ({"velocity_scale": -0.5}, r"velocity_scale must be in \(0, 1\]"),
        ({"velocity_scale": 0.0}, r"velocity_scale must be in \(0, 1\]"),
        # just past the largest weight ratio (its fractional part matters)
        ({"w_track": 1e15 + 0.5, "epsilon": 1.0}, r"must be <= 1e\+15"),
        # a Hessian singular to rounding: quadprog refused it and the fallback solve raised
        ({"w_track": 4.5e11, "epsilon": 1e-6}, r"max\(w_track, w_vs\) / epsilon must be <= 1e\+15"),
        ({"w_vs": 0.0, "epsilon": 1e-300}, r"got 1e\+300; raise epsilon"),
        ({"epsilon_rel": 1e-16}, r"epsilon_rel must be >= 1e-15.*raise epsilon_rel"),
        ({"w_vs": 1.0, "lam_rel": 0.1}, "give w_vs .absolute. or lam_rel .*not both"),
        ({"epsilon": 1e-6, "epsilon_rel": 1e-4}, "give epsilon .absolute. or epsilon_rel"),
        ({"epsilon_rel": 0.0}, "epsilon_rel must be > 0"),
        ({"lam_rel": 0.0}, "lam_rel must be > 0"),
        ({"lam_rel": -0.1}, "lam_rel must be > 0"),
        ({"lam_rel": float("nan")}, "lam_rel must be > 0"),
        ({"lam_rel": float("inf")}, "lam_rel must be > 0"),
        ({"epsilon_rel": float("inf")}, "epsilon_rel must be > 0"),
        ({"lam_rel": True}, "lam_rel must be > 0, got True"),
        ({"epsilon_rel": "1e-5"}, "epsilon_rel must be > 0, got '1e-5'"),
        ({"w_track": 0.0}, "epsilon_rel is relative to w_track, which is 0"),
        ({"w_track": 0.0, "w_vs": 1.0}, "epsilon_rel is relative to w_track, which is 0"),
        ({"suppression": "partial"}, r"suppression must be one of \['added', 'total'\]"),
        ({"w_track": -0.5}, "w_track must be >= 0"),
    ],
)
def test_qp_bad_parameters(params, message):
    with pytest.raises(ResolverError, match=message):
        QP(**params)


# ------------------------------------------------------------------- registry


class MyResolver(Resolver):
    """A user resolver: scaled pseudoinverse tracking."""

    def __init__(self, gain: float = 1.0):
        self.gain = gain

    def solve(self, kin, v_ref, ref):
        return Resolution(self.gain * np.linalg.pinv(kin.J) @ v_ref, {"gain": self.gain})


class OtherResolver(MyResolver):
    pass


def test_register_user_resolver(robot, kin, monkeypatch):
    from trep_pin.resolvers import registry

    # a registration of here, gone after it (other tests list the registered resolvers)
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    register_resolver("test_user_resolver")(MyResolver)
    assert "test_user_resolver" in available_resolvers()
    assert MyResolver.name == "test_user_resolver"
    register_resolver("test_user_resolver")(MyResolver)  # same class again: fine
    res = make_resolver("test_user_resolver", {"gain": 2.0})
    assert isinstance(res, MyResolver) and res.gain == 2.0
    assert repr(res) == "MyResolver(gain=2.0)"
    dq = res.solve(kin, V_REF, REF).dq
    np.testing.assert_allclose(kin.J @ dq, 2.0 * V_REF, atol=1e-12)
    with pytest.raises(ResolverError, match="'test_user_resolver' is already registered"):
        register_resolver("test_user_resolver")(OtherResolver)
    with pytest.raises(ResolverError, match=r"no parameter 'bogus'.*\['gain'\]"):
        make_resolver("test_user_resolver", {"bogus": 1})


def test_a_registered_module_imported_again_by_its_path_registers_its_class_again(
    tmp_path, monkeypatch
):
    """``import my_resolvers`` (which registers ``my_dls``), then a recipe naming
    ``my_resolvers.py:DampedLS``, or a notebook cell run twice: the same class defined a
    second time was 'already registered'; another class under the name still is."""
    import importlib
    import sys

    from trep_pin.resolvers import registry

    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    (tmp_path / "my_regs.py").write_text(
        "from trep_pin.resolvers import Pinv, register_resolver\n"
        "@register_resolver('my_dls_twice')\n"
        "class DampedLS(Pinv):\n"
        "    pass\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    by_name = importlib.import_module("my_regs")
    by_path = make_resolver(str(tmp_path / "my_regs.py") + ":DampedLS")
    assert type(by_path).__qualname__ == "DampedLS" and type(by_path) is not by_name.DampedLS
    importlib.reload(sys.modules["my_regs"])  # the cell again
    with pytest.raises(ResolverError, match=r"'my_dls_twice' is already registered, by DampedLS"):
        register_resolver("my_dls_twice")(OtherResolver)


def test_make_resolver_from_class():
    res = make_resolver(MyResolver, {"gain": 0.5})
    assert type(res) is MyResolver and res.gain == 0.5


def test_resolver_from_file(tmp_path, robot, kin):
    file = tmp_path / "my_resolvers.py"
    file.write_text(
        "import numpy as np\n"
        "from trep_pin.resolvers import Resolution, Resolver\n\n"
        "class FileResolver(Resolver):\n"
        "    def __init__(self, scale=1.0):\n"
        "        self.scale = scale\n\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        return Resolution(self.scale * np.linalg.pinv(kin.J) @ v_ref)\n\n"
        "class NotAResolver:\n"
        "    pass\n"
    )
    res = make_resolver(f"{file}:FileResolver", {"scale": 3.0})
    assert type(res).__name__ == "FileResolver" and isinstance(res, Resolver)
    res.setup(robot, DT, GAINS)
    np.testing.assert_allclose(kin.J @ res.solve(kin, V_REF, REF).dq, 3 * V_REF, atol=1e-12)
    # relative to a base directory
    rel = make_resolver("my_resolvers.py:FileResolver", base_dir=tmp_path)
    assert type(rel).__name__ == "FileResolver"
    with pytest.raises(ResolverError, match="is not a subclass of trep_pin.Resolver"):
        make_resolver(f"{file}:NotAResolver")
    with pytest.raises(ResolverError, match=r"has no 'Missing'"):
        make_resolver(f"{file}:Missing")
    with pytest.raises(ResolverError, match=r"file .*nowhere\.py not found"):
        make_resolver(f"{tmp_path / 'nowhere.py'}:FileResolver")


def test_resolver_from_broken_file(tmp_path):
    file = tmp_path / "broken_resolver.py"
    file.write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ResolverError, match=r"importing .*broken_resolver\.py failed: boom"):
        make_resolver(f"{file}:Anything")


def test_resolver_from_module_path():
    res = make_resolver("trep_pin.resolvers.pseudoinverse:PinvSC", {"mode": "damped"})
    assert isinstance(res, PinvSC) and res.mode == "damped"
    with pytest.raises(ResolverError, match="cannot import module 'no_such_pkg.mod'"):
        make_resolver("no_such_pkg.mod:Cls")


def test_unknown_resolver_names_the_available_ones():
    with pytest.raises(ResolverError, match=r"unknown resolver 'magic'.*'exact'.*'pinv_sc'"):
        make_resolver("magic")


def test_unknown_parameter_is_named():
    with pytest.raises(ResolverError, match=r"'pinv_sc' has no parameter 'gamma'.*'mode'"):
        make_resolver("pinv_sc", {"gamma": 1.0})


def test_non_resolver_classes_refused():
    with pytest.raises(ResolverError, match="is not a subclass"):
        make_resolver(dict)
    with pytest.raises(ResolverError, match="is not a Resolver subclass"):
        register_resolver("not_a_resolver")(dict)
    assert "not_a_resolver" not in available_resolvers()
    for name in (3, None, "my resolver", "mine.py:Mine", ""):  # the registry stays sortable
        with pytest.raises(ResolverError, match="expected a name like my_resolver"):
            register_resolver(name)
    assert available_resolvers() == sorted(available_resolvers())

    class Abstract(Resolver):
        pass

    with pytest.raises(ResolverError, match=r"does not implement solve\(\)"):
        make_resolver(Abstract)


EXITING = {
    "exit at import": ("import sys\nsys.exit(0)\n", "it called sys.exit(0) at {file}:2"),
    "exit with a message": ("raise SystemExit('bye')\n", "it called sys.exit('bye') at {file}:1"),
    "base exception": (
        "class Odd(BaseException):\n    pass\nraise Odd('odd')\n",
        "odd (Odd at {file}:3)",
    ),
}


@pytest.mark.parametrize("text,expect", EXITING.values(), ids=EXITING.keys())
def test_a_resolver_file_that_exits_at_import_is_an_error_naming_it(tmp_path, text, expect):
    file = tmp_path / "exits.py"
    file.write_text(text)
    with pytest.raises(ResolverError) as info:
        make_resolver(f"{file}:Anything")
    assert f"importing {file} failed: " + expect.format(file=file) in str(info.value)
    with pytest.raises(ResolverError):  # not left half-imported: it fails again
        make_resolver(f"{file}:Anything")


def test_a_resolver_that_exits_when_built_is_an_error_naming_its_file(tmp_path):
    file = tmp_path / "builds.py"
    file.write_text(
        "import sys\n"
        "from trep_pin.resolvers import Resolution, Resolver\n\n"
        "class Quits(Resolver):\n"
        "    def __init__(self, code=3):\n"
        "        sys.exit(code)\n\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        return Resolution(kin.q * 0)\n"
    )
    with pytest.raises(ResolverError) as info:
        make_resolver(f"{file}:Quits", {"code": 4})
    msg = str(info.value)
    assert f"resolver Quits ({file}): constructing it with {{'code': 4}} failed" in msg
    assert f"it called sys.exit(4) at {file}:6" in msg


def test_the_cli_reports_a_resolver_that_exits_with_status_2(tmp_path, capsys):
    import yaml

    from trep_pin.cli import main

    (tmp_path / "exits.py").write_text("import sys\nsys.exit(0)\n")
    data = yaml.safe_load((TREP_R_URDF.parents[1] / "recipes" / "trep_r_pinv.yaml").read_text())
    data["robot"]["urdf"] = str(TREP_R_URDF)
    data["resolver"] = {"name": "exits.py:Anything"}
    recipe = tmp_path / "exits.yaml"
    recipe.write_text(yaml.safe_dump(data))
    assert main(["run", str(recipe), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert f"{recipe}: resolver.name: " in err and "it called sys.exit(0)" in err
    assert not (tmp_path / "out").exists()


def test_inspect_resolver_reads_a_file_without_running_it(tmp_path):
    file = tmp_path / "lab.py"
    file.write_text(
        "raise SystemExit('this file must not run')\n"
        "try:\n"
        "    from numpy import ndarray as Imported\n"
        "except ImportError:\n"
        "    pass\n"
        "from trep_pin import Resolver\n"
        "Alias = object\n"
        "class Lab(Resolver):\n"
        "    def __init__(self, gain=1.0, *, mode='a'):\n"
        "        pass\n"
        "class Open(Resolver):\n"
        "    def __init__(self, **kwargs):\n"
        "        pass\n"
        "class Needs(Resolver):\n"
        "    def __init__(self, beta, mode='a', *, w, scale=1.0, **more):\n"
        "        pass\n"
        "class NoBase:\n"
        "    pass\n"
        "class Plain(object):\n"
        "    pass\n"
        "def solve(kin, v_ref, ref):\n"
        "    pass\n"
    )
    for name in ("Lab", "Alias", "Imported", "Open"):
        assert inspect_resolver(f"{file}:{name}") == f"{file} read without running it"
    assert inspect_resolver("lab.py:Lab", {"gain": 2, "mode": "b"}, tmp_path)
    assert inspect_resolver(f"{file}:Open", {"anything": 1})
    with pytest.raises(
        ResolverError, match=r"has no parameter 'gian'; its parameters are \['gain', 'mode'\]"
    ):
        inspect_resolver(f"{file}:Lab", {"gian": 2})
    # check said "ok" where run refused: __init__() missing a required argument
    with pytest.raises(ResolverError, match=r"__init__ needs 'beta', 'w' \(no default\)") as err:
        inspect_resolver(f"{file}:Needs", {})
    assert err.value.field == "params"
    with pytest.raises(ResolverError, match=r"needs 'w' \("):
        inspect_resolver(f"{file}:Needs", {"beta": 1, "extra": 2})
    assert inspect_resolver(f"{file}:Needs", {"beta": 1, "w": 2})
    with pytest.raises(ResolverError, match="defines no 'Nothing' at its top level"):
        inspect_resolver(f"{file}:Nothing")
    for name in ("NoBase", "Plain"):  # run refuses them: "not a subclass of trep_pin.Resolver"
        with pytest.raises(ResolverError, match=f"class '{name}' of .* has no base class"):
            inspect_resolver(f"{file}:{name}")
    with pytest.raises(ResolverError, match="defines 'solve' as a function; expected a class"):
        inspect_resolver(f"{file}:solve")
    (tmp_path / "bad.py").write_text("class Broken(:\n")
    with pytest.raises(ResolverError, match=r"bad\.py:1 does not parse"):
        inspect_resolver(f"{tmp_path / 'bad.py'}:Broken")
    with pytest.raises(ResolverError, match="not found"):
        inspect_resolver(f"{tmp_path / 'none.py'}:X")


def test_inspect_resolver_finds_modules_without_importing_them(tmp_path, monkeypatch):
    pkg = tmp_path / "lab_pkg_unimported"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("raise SystemExit('must not run')\n")
    (pkg / "mod.py").write_text("raise SystemExit('must not run')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert "not imported" in inspect_resolver("lab_pkg_unimported.mod:Cls")
    assert "lab_pkg_unimported" not in sys.modules
    with pytest.raises(ResolverError, match="cannot find module 'lab_pkg_unimported.nope'"):
        inspect_resolver("lab_pkg_unimported.nope:Cls")
    assert is_user_code("lab_pkg_unimported.mod:Cls") and is_user_code("x.py:Cls")
    assert not is_user_code("pinv_sc") and not is_user_code("trep_pin.resolvers:PinvSC")


def _urdf_limits(joint: str) -> tuple[float, float]:
    """A joint's position limits read from the URDF file itself [rad]."""
    import xml.etree.ElementTree as ET

    j = next(j for j in ET.parse(TREP_R_URDF).getroot().iter("joint") if j.get("name") == joint)
    limit = j.find("limit")
    return float(limit.get("lower")), float(limit.get("upper"))


@pytest.mark.parametrize("joint", [1, 2])
def test_qp_respects_lower_position_limits_from_the_urdf(robot, joint):
    """The lower bound written from the URDF's numbers, not from the code under test."""
    lower, _ = _urdf_limits(f"joint{joint + 1}")
    assert lower == pytest.approx(-2.618, abs=1e-3)  # -150 deg
    q = np.array([0.3, 1.2, -0.9])
    q[joint] = lower + 1e-3
    kin = robot.kinematics(DXI, q)
    res = setup(robot, "qp", {"w_vs": 1e-6, "limit_horizon": 0.05})
    lb = (lower + 5e-4 - q[joint]) / 0.05  # -0.01 rad/s: the margin reached over the horizon
    assert lb == pytest.approx(-0.01)
    e = np.zeros(3)
    e[joint] = -1.0
    v = kin.J @ e  # a task velocity whose pseudoinverse solution drives the joint down fast
    assert (np.linalg.pinv(kin.J) @ v)[joint] < 10 * lb
    dq = res.solve(kin, v, REF).dq
    assert lb - 1e-9 <= dq[joint] <= 0.0
    assert dq[joint] == pytest.approx(lb, abs=1e-6)  # the bound is active


def test_qp_weight_ratio_at_the_limit_is_accepted():
    assert QP(w_track=1e15, epsilon=1.0).w_track == 1e15


def test_qp_soft_tracking_reports_no_fallback(robot, kin):
    out = setup(robot, "qp").solve(kin, V_REF, REF)
    assert out.diagnostics == {"qp_fallback": 0.0}


def test_qp_without_redundancy_warns_and_runs_and_without_w_vs_does_not_warn():
    import warnings

    robot3 = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y", "rz")))
    with pytest.warns(UserWarning, match="qp: the arm has no redundancy left"):
        res = setup(robot3, "qp")
    assert res.solve(robot3.kinematics(DXI, Q_POS), np.zeros(3), REF).dq.shape == (3,)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        setup(robot3, "qp", {"w_vs": 0.0})


def test_qp_defaults_are_the_readme_s():
    assert QP().params() == {"w_track": 1.0, "lam_rel": 0.2, "epsilon_rel": 1e-5,
                             "suppression": "added", "tracking": "soft", "limit_horizon": 0.05,
                             "velocity_scale": 1.0}  # fmt: skip
    assert QP(w_vs=1.0, epsilon=1e-6).params() == {
        "w_track": 1.0, "w_vs": 1.0, "epsilon": 1e-6, "suppression": "added", "tracking": "soft",
        "limit_horizon": 0.05, "velocity_scale": 1.0}  # fmt: skip


@pytest.mark.parametrize(
    "params, message",
    [({"epsilon": -1e-6}, "epsilon must be > 0"), ({"limit_horizon": -0.05}, "limit_horizon")],
)
def test_qp_negative_parameters_are_refused(params, message):
    with pytest.raises(ResolverError, match=message):
        QP(**params)


def test_qp_hard_tracking_from_a_string_built_at_run_time(robot, kin):
    """A recipe's ``tracking: hard`` is a string read from YAML, not the literal."""
    mode = "".join(["ha", "rd"])
    out = setup(robot, "qp", {"tracking": mode, "w_vs": 1.0}).solve(kin, V_REF, REF)
    np.testing.assert_allclose(kin.J @ out.dq, V_REF, atol=1e-9)  # an equality: exact


def test_qp_bounds_in_the_margin_band_and_without_any_limit(robot, tmp_path):
    import xml.etree.ElementTree as ET

    res = setup(robot, "qp", {"limit_horizon": 0.05})
    q = np.array([0.3, 1.2, robot.q_max[2] - 1e-4])  # within the 0.5 mrad margin
    lb, ub = res.bounds(q)
    assert ub[2] == pytest.approx((robot.q_max[2] - 5e-4 - q[2]) / 0.05) and ub[2] < 0
    # joint 1 continuous and with no velocity limit: the QP's finite stand-in, 1e3
    root = ET.parse(TREP_R_URDF).getroot()
    j1 = next(j for j in root.iter("joint") if j.get("name") == "joint1")
    j1.set("type", "continuous")
    limit = j1.find("limit")
    for key in ("lower", "upper"):
        limit.attrib.pop(key)
    limit.set("velocity", "0")
    path = tmp_path / "free_joint1.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    free = Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))
    lb, ub = setup(free, "qp").bounds(Q_POS)
    assert (lb[0], ub[0]) == (-1e3, 1e3)


@pytest.mark.parametrize("side, scale", [("upper", 1.0), ("lower", 0.1)])
def test_qp_at_an_active_bound_is_the_constrained_optimum(robot, side, scale):
    """With joint 3 on its bound the QP's answer minimises the objective over the other two
    joints: the normal equations with dq_3 fixed, solved here (not the unconstrained answer
    clipped)."""
    q = np.array([0.3, 1.2, (robot.q_max if side == "upper" else robot.q_min)[2]])
    q[2] += -1e-3 if side == "upper" else 1e-3
    kin = robot.kinematics(DXI, q)
    res = setup(robot, "qp", {"w_vs": 1e-3, "epsilon": 1e-6, "suppression": "total",
                              "limit_horizon": 0.05})  # fmt: skip
    lb, ub = res.bounds(q)
    e = np.array([0.0, 0.0, 1.0 if side == "upper" else -1.0])
    v = kin.J @ (scale * e) + scale * np.array([0.01, -0.02])  # the other joints within 6 rad/s
    dq = res.solve(kin, v, REF).dq
    bound = ub[2] if side == "upper" else lb[2]
    assert dq[2] == pytest.approx(bound, abs=1e-9)
    # the objective w_t |J dq - v|² + w_vs |H_bm dq - G_b Δξ|² + ε |dq|² with dq_3 = bound
    A = np.vstack((kin.J, np.sqrt(1e-3) * kin.H_bm, np.sqrt(1e-6) * np.eye(3)))
    b = np.concatenate((v, np.sqrt(1e-3) * (G_B @ DXI), np.zeros(3)))
    free = np.linalg.lstsq(A[:, :2], b - A[:, 2] * bound, rcond=None)[0]
    np.testing.assert_allclose(dq[:2], free, rtol=1e-7, atol=1e-10)
    assert np.all(dq[:2] > lb[:2]) and np.all(dq[:2] < ub[:2])  # only joint 3 is on a bound


@pytest.mark.parametrize("locked", [{}, {"joint3": 0.0}])
def test_exact_refuses_an_arm_without_redundancy(locked):
    """n = m and n < m (joint 3 held): no null space for eq. (7)."""
    robot = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y", "rz")),
                            locked_joints=locked)  # fmt: skip
    assert robot.n <= robot.m
    with pytest.raises(ResolverError, match="exact: no redundancy left"):
        setup(robot, "exact")


@pytest.mark.parametrize("mode", ["constant", "proportional", "exact"])
def test_pinv_sc_lam_counts_only_in_damped_mode(mode):
    for lam in (0.0, -1.0):
        assert make_resolver("pinv_sc", {"mode": mode, "lam": lam}).params()["mode"] == mode
    with pytest.raises(ResolverError, match="lam must be positive for mode 'damped'"):
        make_resolver("pinv_sc", {"mode": "damped", "lam": 0.0})


def test_pinv_sc_damped_mode_from_a_string_built_at_run_time():
    """A recipe's mode is a string read from YAML, not the literal: the same law, in the
    scalar b_b and in the projector form (the 4R on a one-axis base: J_vs is 3 x 4)."""
    from conftest import ROOT

    from trep_pin.mount import Mount, mount

    mode = "".join(["dam", "ped"])
    res = make_resolver("pinv_sc", {"mode": mode, "lam": 2.0})
    assert res.b_b_of(3.0) == pytest.approx(3.0 / (9.0 + 4.0))
    base = Mount(("x",), stiffness=200.0, damping=0.4, mass=0.5, inertia=[1e-3] * 3)
    robot = mount(ROOT / "robots" / "planar_4r.urdf", base, Task("tip", ("x", "y")))
    kin = robot.kinematics(DXI, np.radians([117.0, -40.0, -35.0, -25.0]))
    assert kin.J_vs is None  # the projector form
    literal = make_resolver("pinv_sc", {"mode": "damped", "lam": 2.0})
    for r in (res, literal):
        r.setup(robot, DT, Gains(np.eye(2), G_B))
    np.testing.assert_array_equal(res.solve(kin, V_REF, REF).dq, literal.solve(kin, V_REF, REF).dq)
    # the damped projector form, written out: P H_bmᵀ (H_bm P H_bmᵀ + λ²)⁻¹ G_b Δξ
    P = nullspace_projector(kin.J)
    PH = P @ kin.H_bm.T
    expected = PH @ np.linalg.solve(kin.H_bm @ PH + 4.0 * np.eye(1), G_B @ DXI)
    np.testing.assert_allclose(res.null_motion(kin, DXI, G_B)[0], expected, rtol=1e-10)


def test_pinv_sc_defaults_and_its_scalar_b_b_in_every_mode():
    assert make_resolver("pinv_sc").params() == {"mode": "damped", "lam_rel": 0.2}
    assert make_resolver("pinv_sc", {"mode": "damped"}).params() == {
        "mode": "damped",
        "lam_rel": 0.2,
    }
    # a b_b given alone is the paper's constant b_b; mode constant alone takes its 1e4
    assert make_resolver("pinv_sc", {"b_b": 7.0}).params() == {"mode": "constant", "b_b": 7.0}
    assert make_resolver("pinv_sc", {"mode": "constant"}).params() == {
        "mode": "constant",
        "b_b": 1e4,
    }
    with pytest.raises(ResolverError, match="b_b and lam given without a mode"):
        make_resolver("pinv_sc", {"b_b": 7.0, "lam": 1e-5})
    with pytest.raises(ResolverError, match="give lam .absolute. or lam_rel"):
        make_resolver("pinv_sc", {"lam": 1e-5, "lam_rel": 0.1})
    with pytest.raises(ResolverError, match="lam_rel must be positive"):
        make_resolver("pinv_sc", {"lam_rel": 0.0})
    with pytest.raises(ResolverError, match="lam must be positive"):
        make_resolver("pinv_sc", {"mode": "damped", "lam": -1.0})
    with pytest.raises(ResolverError, match="lam must be positive"):
        make_resolver("pinv_sc", {"mode": "".join(["dam", "ped"]), "lam": 0.0})
    constant = make_resolver("pinv_sc", {"mode": "".join(["con", "stant"]), "b_b": 7.0})
    assert constant.b_b_of(0.3) == 7.0
    exact = make_resolver("pinv_sc", {"mode": "".join(["ex", "act"])})
    for det in (1.0, -1.0, 2.0, -0.5):
        assert exact.b_b_of(det) == 1.0 / det
    assert exact.b_b_of(0.0) == math.inf
    proportional = make_resolver("pinv_sc", {"mode": "proportional", "b_b": 3.0})
    assert proportional.b_b_of(-2.0) == -6.0


# ------------------------------------------------- the Resolver base class and the registry
def test_a_resolution_is_immutable():
    out = Resolution(np.zeros(3), {"a": 1.0})
    with pytest.raises(dataclasses.FrozenInstanceError):
        out.dq = np.ones(3)


class _Counting(Resolver):
    """Counts its setups and resets."""

    def __init__(self):
        self.setups = self.resets = 0

    def setup(self, robot, control_period, gains):
        super().setup(robot, control_period, gains)
        self.setups += 1

    def reset(self):
        self.resets += 1

    def solve(self, kin, v_ref, ref):
        return Resolution(np.zeros(kin.n))


def test_begin_sets_up_again_only_when_the_robot_the_period_or_a_gain_changes(robot):
    other = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y")))
    res = _Counting()
    steps = [
        (robot, DT, GAINS, 1),  # first: set up
        (robot, DT, GAINS, 1),  # the same: not again
        (robot, DT, Gains(np.eye(2), G_B.copy()), 1),  # equal gains, new arrays
        (other, DT, GAINS, 2),  # an equal but other robot
        (other, 2 * DT, GAINS, 3),
        (other, 2 * DT, Gains(2 * np.eye(2), G_B), 4),  # K
        (other, 2 * DT, Gains(2 * np.eye(2), 2 * G_B), 5),  # G_b
        (other, 2 * DT, Gains(2 * np.eye(2), 2 * G_B), 5),
        (other, DT, Gains(2 * np.eye(2), 2 * G_B), 6),  # a shorter period again
    ]
    for i, (rob, period, gains, setups) in enumerate(steps, start=1):
        res.begin(rob, period, gains)
        assert (res.setups, res.resets) == (setups, i), i
        assert res.robot is rob and res.control_period == period
        assert np.array_equal(res.gains.K, gains.K) and np.array_equal(res.gains.G_b, gains.G_b)


def test_a_setup_that_refused_is_made_again_by_the_next_begin(robot):
    """``super().setup()`` stores the robot before a subclass's own check refuses it: the
    next ``begin()`` took it as set up and ran (a resolver for 6 joints on TREP-R's 3, the
    built-in ``pinv_sc`` on an arm without redundancy, on a rerun of the cell)."""

    class SixJoints(_Counting):
        def setup(self, robot, control_period, gains):
            super().setup(robot, control_period, gains)
            if robot.n != 6:
                raise ResolverError(f"expected 6 arm joints, got {robot.n}")

    res = SixJoints()
    for _ in range(2):
        with pytest.raises(ResolverError, match="expected 6 arm joints, got 3"):
            res.begin(robot, DT, GAINS)
    assert res.setups == 2 and res.resets == 0


def test_params_record_the_outermost_constructor_by_the_kind_of_each_parameter():
    class Kinds(Resolver):
        def __init__(self, a, *rest, b=2.0, **extra):
            self.a = a

        def solve(self, kin, v_ref, ref):
            return Resolution(np.zeros(kin.n))

    assert Kinds(1.0, 5, 6, b=3.0, c=4.0).params() == {"a": 1.0, "b": 3.0, "c": 4.0}
    assert Kinds(a=1.0).params() == {"a": 1.0, "b": 2.0}


def test_a_subclass_of_a_shipped_resolver_keeps_its_own_and_its_bases_parameters():
    """A PinvSC of one's own with a ``ramp`` was recorded as a plain PinvSC (two runs of
    other ramps had the same resolver cell in a comparison); a QP of one's own that passes
    ``**kwargs`` on lost the QP's parameters.  The outermost call's are kept as given, its
    bases' added where it did not name them."""
    from trep_pin.resolvers import QP, PinvSC

    class Ramped(PinvSC):
        def __init__(self, ramp=1.0, **kwargs):
            super().__init__(**kwargs)
            self.ramp = ramp

    class Weighted(QP):
        def __init__(self, ramp=1.0, **kwargs):
            super().__init__(**kwargs)

    assert repr(Ramped(ramp=0.5, lam=3e-5)) == "Ramped(mode='damped', lam=3e-05, ramp=0.5)"
    assert repr(Ramped(ramp=2.0, lam=3e-5)) != repr(Ramped(ramp=0.5, lam=3e-5))
    w = Weighted(ramp=0.5, w_track=2.0).params()
    assert w["ramp"] == 0.5 and w["w_track"] == 2.0 and w["tracking"] == "soft"
    assert w == {"ramp": 0.5, **QP(w_track=2.0).params()}


def test_a_resolver_taking_any_keyword_accepts_any_parameter():
    class Open(Resolver):
        def __init__(self, **anything):
            self.anything = anything

        def solve(self, kin, v_ref, ref):
            return Resolution(np.zeros(kin.n))

    assert make_resolver(Open, {"gian": 2}).anything == {"gian": 2}


def _legacy_classes():
    """Resolvers of the 0.x interface: both methods old, only solve, only setup."""
    with pytest.warns(DeprecationWarning) as both:

        class Both(Resolver):
            def setup(self, robot, control_period):
                self.seen_setup = (robot, control_period)

            def solve(self, kin, v_ref, dxi, G_b):
                return Resolution(np.full(kin.n, float((G_b @ dxi)[0])))

    with pytest.warns(DeprecationWarning) as old_solve:

        class OldSolve(Resolver):
            def solve(self, kin, v_ref, dxi, G_b):
                return Resolution(np.full(kin.n, float((G_b @ dxi)[0])))

    with pytest.warns(DeprecationWarning) as old_setup:

        class OldSetup(Resolver):
            def setup(self, robot, control_period):
                self.seen_setup = (robot, control_period)

            def solve(self, kin, v_ref, ref):
                return Resolution(np.full(kin.n, float((self.gains.G_b @ kin.dxi)[0])))

    return {
        "Both": (Both, both),
        "OldSolve": (OldSolve, old_solve),
        "OldSetup": (OldSetup, old_setup),
    }


def test_a_resolver_of_the_old_interface_runs_with_a_warning_at_its_class(robot, kin):
    old = {"Both": ["setup(robot, control_period)", "solve(kin, v_ref, dxi, G_b)"],
           "OldSolve": ["solve(kin, v_ref, dxi, G_b)"], "OldSetup": ["setup(robot, control_period)"]}  # fmt: skip
    source = Path(__file__).read_text(encoding="utf-8").splitlines()
    for name, (cls, caught) in _legacy_classes().items():
        (w,) = caught.list
        assert w.filename == __file__, name  # the class statement
        assert source[w.lineno - 1].strip() == f"class {name}(Resolver):"
        for method in ("setup", "solve"):  # wrapped, still named as written
            if method in cls.__dict__:
                assert cls.__dict__[method].__qualname__.endswith(f"{name}.{method}"), name
        text = str(w.message)
        assert text.startswith(
            f"resolver _legacy_classes.<locals>.{name}: " + " and ".join(old[name])
        )
        res = cls()
        res.setup(robot, DT, GAINS)
        assert res.gains is GAINS and res.control_period == DT
        if name != "OldSolve":
            assert res.seen_setup == (robot, DT)
        dq = res.solve(kin, V_REF, REF).dq  # dxi is kin.dxi, G_b the gains'
        np.testing.assert_array_equal(dq, np.full(3, G_DXI))


def test_a_resolver_of_the_current_interface_with_optional_arguments_is_not_old():
    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)

        class Optional(Resolver):
            def setup(self, robot, control_period, gains, extra=None):
                super().setup(robot, control_period, gains)

            def solve(self, kin, v_ref, ref, extra=None):
                return Resolution(np.zeros(kin.n))

        class Neither(Resolver):  # neither interface: not taken for the old one either
            def setup(self, robot):
                pass

            def solve(self, kin, v_ref, ref, a, b):
                return Resolution(np.zeros(kin.n))

    # not wrapped: the methods are the ones written (a wrapper takes the old arguments)
    assert Optional.solve.__code__.co_argcount == 5 and Optional.setup.__code__.co_argcount == 5
    assert Neither.solve.__code__.co_argcount == 6


class _Law(Resolver):
    """A law that checks the redundancy in its setup, as the built-ins do."""

    def __init__(self, required=True):
        self.required = required

    def setup(self, robot, control_period, gains):
        super().setup(robot, control_period, gains)
        check_redundancy(robot, "law", required=self.required)

    def solve(self, kin, v_ref, ref):
        return Resolution(np.zeros(kin.n))


@pytest.mark.parametrize(
    ("nmk", "warns"),
    [
        ((5, 2, 1), False),
        ((5, 2, 2), False),
        ((5, 2, 3), False),  # k = n - m
        ((5, 2, 4), True),
        ((3, 2, 1), False),
        ((3, 2, 2), True),
    ],
)
def test_check_redundancy_warns_of_partial_suppression_exactly_where_k_exceeds_n_minus_m(
    nmk, warns
):
    n, m, k = nmk
    robot = SimpleNamespace(n=n, m=m, k=k)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        line = inspect.currentframe().f_lineno + 1
        _Law().setup(robot, DT, GAINS)
    assert len(caught) == int(warns), nmk
    if warns:
        (w,) = caught
        assert issubclass(w.category, PartialSuppressionWarning)
        assert (w.filename, w.lineno) == (__file__, line)  # the caller of the law's setup
        assert (
            f"law: vibration suppression can only be partial (n = {n} arm joints, m = {m} task "
            f"coordinates, k = {k} base coordinates): the n - m = {n - m} redundant joint(s) "
            f"act on at most {n - m} of the {k} base coordinates"
        ) in str(w.message)


@pytest.mark.parametrize("nm", [(2, 2), (1, 2)])
def test_check_redundancy_without_a_null_space(nm):
    n, m = nm
    robot = SimpleNamespace(n=n, m=m, k=1)
    with pytest.raises(ResolverError, match=f"law: the arm has no redundancy .*n = {n} arm joints"):
        _Law().setup(robot, DT, GAINS)
    with pytest.warns(PartialSuppressionWarning, match="can only trade tracking") as caught:
        line = inspect.currentframe().f_lineno + 1
        _Law(required=False).setup(robot, DT, GAINS)
    assert (caught.list[0].filename, caught.list[0].lineno) == (__file__, line)


@pytest.mark.parametrize("spec", ["lab:", "lab.", ":Cls"])
def test_is_user_code_refuses_a_spec_that_names_no_class(spec):
    with pytest.raises(ResolverError, match="unknown resolver"):
        is_user_code(spec)
    assert not is_user_code(PinvSC)  # a class is not code to load


def test_a_module_path_without_a_dot_is_loaded_not_unknown():
    with pytest.raises(ResolverError, match="cannot import module 'nosuchlabmodule'"):
        make_resolver("nosuchlabmodule:Cls")


def test_a_spec_that_is_neither_a_name_nor_a_class_is_unknown():
    with pytest.raises(ResolverError, match="unknown resolver 42"):
        make_resolver(42)


def test_a_resolver_failing_deep_in_a_library_is_located_in_its_own_file(tmp_path):
    file = tmp_path / "parses.py"
    file.write_text(
        "import shutil\n"
        "from trep_pin.resolvers import Resolution, Resolver\n\n"
        "class Parses(Resolver):\n"
        "    def __init__(self):\n"
        "        shutil.copyfile('/nonexistent/a', '/nonexistent/b')\n\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        return Resolution(kin.q * 0)\n"
    )
    with pytest.raises(ResolverError) as info:
        make_resolver(f"{file}:Parses")
    assert f"(FileNotFoundError at {file}:6)" in str(info.value)  # not shutil's line


def test_a_resolver_class_without_a_source_file_that_fails_when_built():
    def fail(self):
        raise RuntimeError("no")

    cls = type("Nowhere", (Resolver,), {"__init__": fail, "solve": lambda *a: None})
    cls.__module__ = "builtins"  # as a class made in C: inspect finds no file
    with pytest.raises(
        ResolverError, match=r"resolver Nowhere: constructing it with \{\} failed: no"
    ):
        make_resolver(cls)


@pytest.mark.parametrize(
    "body, method, error",
    [
        ("    def setup(self, robot, dt, gains):\n        super().setup(robot, dt, gains)\n"
         "        self.gains.nope\n", "setup", "AttributeError"),
        ("    def reset(self):\n        raise RuntimeError('reset bug')\n", "reset", "RuntimeError"),
    ],
)  # fmt: skip
def test_a_set_up_error_names_its_method_and_its_line(tmp_path, body, method, error):
    """A bug in a resolver's setup() or reset(): the recipe is refused naming the method
    that raised and the line of the code where it did (there is no run to show it)."""
    import yaml

    from trep_pin.exceptions import RecipeError
    from trep_pin.recipe import build_experiment, load_recipe

    root = Path(__file__).resolve().parents[1]
    code = "from trep_pin.resolvers import Pinv\n\n\nclass Mine(Pinv):\n" + body
    (tmp_path / "mine.py").write_text(code)
    data = yaml.safe_load((root / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["robot"]["urdf"] = str(root / "robots" / "trep_r.urdf")
    data["resolver"] = {"name": "mine.py:Mine"}
    (tmp_path / "r.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(RecipeError) as info:
        build_experiment(load_recipe(tmp_path / "r.yaml"))
    line = code.splitlines().index(
        next(x for x in code.splitlines() if "nope" in x or "raise" in x)
    )
    assert info.value.key == "resolver.name"
    assert f"{method}() failed: {error}" in str(info.value)
    assert f"(mine.py, line {line + 1}, in {method})" in str(info.value)


@pytest.mark.parametrize(
    ("key", "value"), [("lam", "abc"), ("lam", [1, 2]), ("lam", True), ("posture_gain", "x")]
)
def test_a_built_in_resolver_s_number_given_no_number_names_its_key(tmp_path, key, value):
    """lam: abc said 'lam must be positive for mode damped, got abc' at resolver.params;
    b_b: abc a TypeError naming no parameter: 'expected a number', at its own key."""
    from conftest import ROOT

    from trep_pin import RecipeError, build_experiment, load_recipe

    recipe = load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml")
    with pytest.raises(RecipeError) as info:
        build_experiment(recipe.with_overrides({f"resolver.params.{key}": value}))
    assert info.value.key == f"resolver.params.{key}"
    assert f"PinvSC: {key}: expected a number, got {value!r}" in str(info.value)


def test_base_coupling_is_the_arms_share_of_the_base_inertia():
    """c^2 = H_bm H_m^-1 H_bm^T / H_b is 1 - S / H_b, S the Schur complement, the base's
    effective mass with the arm free: 1 / (M^-1)_bb of the whole mass matrix."""
    from trep_pin.resolvers.scales import base_coupling

    robot = Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y")))
    kin = robot.kinematics([0.0], np.radians([139.0, -53.0, -60.0]))
    M = np.block([[kin.H_b, kin.H_bm], [kin.H_bm.T, kin.H_m]])
    (c,) = base_coupling(kin)
    assert c * c == pytest.approx(1.0 - 1.0 / (kin.H_b[0, 0] * np.linalg.inv(M)[0, 0]), rel=1e-12)
    assert 0.6 < c < 0.7


def test_a_relative_lam_on_a_base_the_arm_does_not_move_is_refused(tmp_path, capsys):
    """A horizontal planar 4R on a base tilting about y: no motion of the arm moves it, its
    H_bm row (and |det J_vs|) round-off, 1e-23. lam_rel took that as its scale, lam 7e-24,
    b_b -7e21, commands of 1e15 rad/s: check said ok, and the run hung in the guard's QP
    (or diverged in milliseconds). check and run refuse it now, naming the coordinate; an
    absolute lam runs, its huge commands scaled into the bounds by the guard."""
    import json
    import subprocess

    import yaml
    from conftest import ROOT

    from trep_pin.cli import main

    recipe = yaml.safe_load((ROOT / "recipes" / "planar_4r_pinv_sc.yaml").read_text())
    recipe["robot"]["urdf"] = str(ROOT / "robots" / "planar_4r.urdf")
    recipe["robot"]["mount"].update(
        {"axes": ["ry"], "stiffness": 30.0, "damping": 0.1, "max_deflection": 0.5}
    )
    recipe["simulation"]["duration"] = 0.2
    for name, axes in (("tilt", ["ry"]), ("both", ["x", "ry"])):
        recipe["name"] = name
        recipe["robot"]["mount"]["axes"] = axes
        if axes == ["x", "ry"]:
            recipe["robot"]["mount"].update(
                {"stiffness": [200.0, 30.0], "damping": [0.4, 0.1], "max_deflection": [0.1, 0.5]}
            )
        path = tmp_path / f"{name}.yaml"
        path.write_text(yaml.safe_dump(recipe))
        assert main(["check", str(path)]) == 2
        err = capsys.readouterr().err
        assert "resolver.params" in err and "no motion of the arm moves base coordinate" in err
        assert "'base_ry'" in err and "'base_x'" not in err
        assert ("form: projector" in err) == (name == "both")  # square J_vs: det is round-off
    # the lam lam_rel took, given: this arm's run hung at 76 % in quadprog, for good
    (tmp_path / "planar4.urdf").write_text(_planar4_urdf())
    tilt = {
        "name": "tilt",
        "robot": {"urdf": "planar4.urdf", "task": {"frame": "tip", "axes": ["x", "y"]},
                  "mount": {"axes": ["ry"], "stiffness": 30.0, "damping": 0.1, "mass": 0.5,
                            "inertia": 1.0e-3}},
        "initial": {"q_deg": [30, -40, 20, 30]},
        "path": {"type": "arc", "radius": 0.04, "duration": 4.0},
        "gains": {"K": 10.0, "g_b": 10.0},
        "resolver": {"name": "pinv_sc", "params": {"mode": "damped", "lam": 7.08e-24}},
        "simulation": {"duration": 5.0, "control_period": 0.001},
    }  # fmt: skip
    path = tmp_path / "tilt.yaml"
    path.write_text(yaml.safe_dump(tilt))
    run = [sys.executable, "-m", "trep_pin", "run", str(path), "--out", str(tmp_path / "runs")]
    done = subprocess.run([*run, "--no-recording"], capture_output=True, timeout=300)
    assert done.returncode == 0, done.stderr.decode()
    s = json.loads((tmp_path / "runs" / "tilt" / "summary.json").read_text())
    assert s["status"] == "completed" and s["max_abs_dq_cmd"] <= 3.0
    assert "command_saturated" in [w["code"] for w in s["warnings"]]


def _planar4_urdf() -> str:
    """A horizontal planar 4R (axes z), links of 0.1 m and 0.1 kg, limits 2.9 rad, 3 rad/s."""
    inertia = 'ixx="1e-5" ixy="0" ixz="0" iyy="8.3e-5" iyz="0" izz="8.3e-5"'
    limit = '<limit lower="-2.9" upper="2.9" effort="10" velocity="3"/>'
    parts = ['<?xml version="1.0"?>', '<robot name="planar4">',
             '<link name="link0"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" '
             'ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>']  # fmt: skip
    for i in range(1, 5):
        x = 0.0 if i == 1 else 0.1
        parts += [
            f'<joint name="joint{i}" type="revolute"><parent link="link{i - 1}"/>'
            f'<child link="link{i}"/><origin xyz="{x} 0 0"/><axis xyz="0 0 1"/>{limit}</joint>',
            f'<link name="link{i}"><inertial><origin xyz="0.05 0 0"/><mass value="0.1"/>'
            f"<inertia {inertia}/></inertial></link>",
        ]
    parts += ['<joint name="tip_joint" type="fixed"><parent link="link4"/><child link="tip"/>'
              '<origin xyz="0.1 0 0"/></joint>',
              '<link name="tip"><inertial><mass value="0.05"/><inertia ixx="0" ixy="0" ixz="0" '
              'iyy="0" iyz="0" izz="0"/></inertial></link>', "</robot>"]  # fmt: skip
    return "\n".join(parts)
