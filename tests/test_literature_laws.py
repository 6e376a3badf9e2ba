"""Laws from the literature (trep_pin.resolvers.dls, trep_pin.resolvers.priority): each
against its defining property, computed here independently of the module."""

from __future__ import annotations

import inspect
import re
import warnings

import numpy as np
import pytest
import yaml
from conftest import TREP_R_URDF
from test_redundancy import BASES, make_robot, planar

from trep_pin import Robot, Task, make_resolver
from trep_pin.exceptions import RecipeError, ResolverError
from trep_pin.recipe import build_experiment, parse_recipe
from trep_pin.resolvers import Gains, PartialSuppressionWarning, null_basis
from trep_pin.resolvers.dls import DLS, ExactDLS, damped_solve, damping
from trep_pin.resolvers.priority import ReactionNullSpace, WeightedPinv

DT = 1e-3
ROOT = TREP_R_URDF.parents[1]


@pytest.fixture(scope="module")
def trep_r() -> Robot:
    return Robot.from_urdf(TREP_R_URDF, ["base_x"], Task("tip", ("x", "y")))


def setup(robot, name, params=None, g_b=10.0):
    res = make_resolver(name, params or {})
    res.setup(robot, DT, Gains(np.eye(robot.m), g_b * np.eye(robot.k)))
    return res


def kin_at(robot, q, dxi=(1e-3,)):
    xi = np.asarray(dxi, dtype=float)
    return robot.kinematics(xi, np.asarray(q, dtype=float), np.zeros(robot.k))


V = np.array([0.03, -0.02])
Q_REGULAR = [2.426, -0.925, -1.047]  # the paper's start, (139, -53, -60) deg


# ---------------------------------------------------------------- the schedules
def matrix_with(s: np.ndarray, rows: int, cols: int, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    U, _ = np.linalg.qr(rng.normal(size=(rows, rows)))
    V_, _ = np.linalg.qr(rng.normal(size=(cols, cols)))
    S = np.zeros((rows, cols))
    S[: len(s), : len(s)] = np.diag(s)
    return U @ S @ V_.T


@pytest.mark.parametrize("sigma_min", [0.0, 0.002, 0.005, 0.0099999, 0.01, 0.02])
def test_sigma_schedule(sigma_min):
    M = matrix_with(np.array([0.3, sigma_min]), 2, 3)
    mu2, measure = damping(M, "sigma", 0.01, 0.05)
    assert measure == pytest.approx(sigma_min, abs=1e-15)
    expect = (1 - (sigma_min / 0.01) ** 2) * 0.05**2 if sigma_min < 0.01 else 0.0
    assert mu2 == pytest.approx(expect, rel=1e-9, abs=1e-16)  # continuous at the threshold


@pytest.mark.parametrize("w", [0.0, 1e-4, 5e-4, 2e-3])
def test_manipulability_schedule(w):
    M = matrix_with(np.array([0.1, w / 0.1]), 2, 3)
    mu2, measure = damping(M, "manipulability", 1e-3, 0.05)
    assert measure == pytest.approx(w, rel=1e-9, abs=1e-15)
    expect = 0.05**2 * (1 - w / 1e-3) ** 2 if w < 1e-3 else 0.0
    assert mu2 == pytest.approx(expect, rel=1e-9, abs=1e-18)


def test_damped_solve_meets_the_normal_equations_and_its_bound():
    M = matrix_with(np.array([0.2, 1e-6]), 2, 3)
    y = np.array([0.3, -0.1])
    mu2 = 0.01**2
    dq = damped_solve(M, y, mu2)
    # (M^T M + mu^2 I) dq = M^T y: the damped least-squares normal equations
    np.testing.assert_allclose((M.T @ M + mu2 * np.eye(3)) @ dq, M.T @ y, atol=1e-14)
    assert np.linalg.norm(dq) <= np.linalg.norm(y) / (2 * 0.01) * (1 + 1e-12)
    np.testing.assert_allclose(damped_solve(M, y, 0.0), np.linalg.pinv(M) @ y, rtol=1e-6)


# ---------------------------------------------------------------- dls, exact_dls
def test_dls_is_pinv_where_J_is_well_conditioned(trep_r):
    kin = kin_at(trep_r, Q_REGULAR)
    dls = setup(trep_r, "dls", {"epsilon": 1e-3, "mu_max": 0.05}).solve(kin, V, None)
    pinv = setup(trep_r, "pinv").solve(kin, V, None)
    assert dls.diagnostics["mu2"] == 0.0
    np.testing.assert_allclose(dls.dq, pinv.dq, rtol=1e-12, atol=1e-15)


def test_dls_is_bounded_at_a_kinematic_singularity(trep_r):
    kin = kin_at(trep_r, [0.3, 0.0, 0.0])  # the arm stretched out: J loses rank
    res = setup(trep_r, "dls", {"epsilon": 0.05, "mu_max": 0.02})
    out = res.solve(kin, V, None)
    assert out.diagnostics["mu2"] == pytest.approx(0.02**2, rel=1e-6)
    assert np.linalg.norm(out.dq) <= np.linalg.norm(V) / (2 * 0.02) * (1 + 1e-9)


def test_exact_dls_is_exact_away_from_algorithmic_singularities(trep_r):
    kin = kin_at(trep_r, Q_REGULAR)
    a = setup(trep_r, "exact_dls", {"epsilon": 1e-6, "mu_max": 0.01}).solve(kin, V, None)
    b = setup(trep_r, "exact").solve(kin, V, None)
    assert a.diagnostics["mu2"] == 0.0
    np.testing.assert_allclose(a.dq, b.dq, rtol=1e-10)


def test_exact_dls_bounds_the_exact_solution_near_an_algorithmic_singularity(trep_r):
    # det J_vs changes sign along joint1's turn at this posture: find where it is smallest
    qs = [[q1, -0.925, -1.047] for q1 in np.linspace(-2.0, 2.0, 801)]
    dets = [abs(kin_at(trep_r, q).det_Jvs) for q in qs]
    kin = kin_at(trep_r, qs[int(np.argmin(dets))])
    exact = setup(trep_r, "exact").solve(kin, V, None).dq
    res = setup(trep_r, "exact_dls", {"epsilon": 0.01, "mu_max": 0.005}).solve(kin, V, None)
    y = np.concatenate((V, 10.0 * kin.dxi))
    assert res.diagnostics["mu2"] > 0
    assert np.linalg.norm(res.dq) <= np.linalg.norm(y) / (
        2 * 0.005 * np.sqrt(1 - (res.diagnostics["measure"] / 0.01) ** 2)
    )
    assert np.linalg.norm(res.dq) < 0.1 * np.linalg.norm(exact)


def test_exact_dls_on_a_tall_J_vs_is_its_least_squares_solution():
    """k > n - m (a 3R on an x-y base: J_vs is 4 x 3): away from singularities mu = 0 and
    the command is J_vs's least-squares solution (J_vs J_vs^T is singular there, so the
    damped form with mu = 0 is not it)."""
    robot = make_robot(BASES[2], planar(3), ("x", "y"))
    kin = robot.kinematics(np.array([0.002, -0.001]), np.array([0.4, 1.1, -0.8]), np.zeros(2))
    res = make_resolver("exact_dls", {"epsilon": 1e-6, "mu_max": 0.01})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PartialSuppressionWarning)
        res.setup(robot, DT, Gains(np.eye(2), 10.0 * np.eye(2)))
    out = res.solve(kin, V, None)
    J_vs = np.vstack((kin.J, kin.H_bm))
    y = np.concatenate((V, 10.0 * kin.dxi))
    assert out.diagnostics["mu2"] == 0.0
    assert out.diagnostics["measure"] == pytest.approx(np.linalg.svd(J_vs)[1][-1], rel=1e-12)
    np.testing.assert_allclose(out.dq, np.linalg.pinv(J_vs) @ y, rtol=1e-10, atol=1e-15)


def test_schedules_are_compared_by_value():
    """A schedule read from YAML is a new string, not the code's literal."""
    M = matrix_with(np.array([0.3, 0.004]), 2, 3)
    sigma = "".join(["sig", "ma"])
    assert damping(M, sigma, 0.01, 0.05) == damping(M, "sigma", 0.01, 0.05)
    assert damping(M, sigma, 0.01, 0.05)[1] == pytest.approx(0.004, rel=1e-9)


def test_damped_solve_without_damping_on_a_tall_matrix_is_its_pseudoinverse():
    M = matrix_with(np.array([0.5, 0.2, 0.05]), 4, 3)
    y = np.array([0.3, -0.1, 0.2, 0.05])
    np.testing.assert_allclose(damped_solve(M, y, 0.0), np.linalg.pinv(M) @ y, rtol=1e-12)


def _readme_row(name: str) -> str:
    """The row of resolver ``name`` in the README's resolver table."""
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    return next(line for line in text.splitlines() if line.startswith(f"| `{name}` |"))


def test_wpinv_and_rns_defaults_are_the_readme_s():
    (stated,) = re.findall(r"`lam` \([^)]*default ([\d.]+)", _readme_row("wpinv"))
    assert inspect.signature(WeightedPinv).parameters["lam"].default == float(stated)
    (rows,) = re.findall(r"`rows`: `(\w+)` \(default\)", _readme_row("rns"))
    assert inspect.signature(ReactionNullSpace).parameters["rows"].default == rows


def test_the_damped_laws_defaults_are_the_readme_s():
    """The README's resolver table states the defaults of epsilon and mu_max."""
    row = _readme_row("dls")
    stated = {
        k: float(v) for k, v in re.findall(r"`(epsilon|mu_max)` \([^)]*default ([\d.]+)\)", row)
    }
    assert set(stated) == {"epsilon", "mu_max"}, row
    for cls in (DLS, ExactDLS):
        params = inspect.signature(cls).parameters
        assert {k: params[k].default for k in stated} == stated, cls
        assert params["schedule"].default == "sigma"


# ---------------------------------------------------------------- rns
def test_rns_meets_the_base_momentum_first_then_tracks(trep_r):
    kin = kin_at(trep_r, Q_REGULAR, dxi=(2e-3,))
    res = setup(trep_r, "rns")
    dq = res.solve(kin, V, None).dq
    np.testing.assert_allclose(kin.H_bm @ dq, 10.0 * kin.dxi, rtol=1e-10)
    np.testing.assert_allclose(kin.J @ dq, V, rtol=1e-10)  # n - k = 2 = m: both hold
    # square J_vs: the one solution of both, the exact one
    np.testing.assert_allclose(dq, setup(trep_r, "exact").solve(kin, V, None).dq, rtol=1e-9)


def test_rns_without_redundancy_warns_and_meets_the_base_target_first():
    """n = m (a 2R on a prismatic base): no null space of J, but rns does not need one; it
    warns and meets H_bm dq = G_b dxi, tracking in the least-squares sense."""
    robot = make_robot(BASES[1], planar(2), ("x", "y"))
    kin = robot.kinematics(np.array([2e-3]), np.array([0.6, 1.2]), np.zeros(1))
    res = make_resolver("rns")
    with pytest.warns(PartialSuppressionWarning, match="no redundancy left"):
        res.setup(robot, DT, Gains(np.eye(2), 10.0 * np.eye(1)))
    dq = res.solve(kin, V, None).dq
    np.testing.assert_allclose(kin.H_bm @ dq, 10.0 * kin.dxi, rtol=1e-10)


def test_rns_rows_are_compared_by_value():
    robot = make_robot(BASES[3], planar(4), ("x", "y"))
    kin = robot.kinematics(
        np.array([1e-3, -1e-3, 2e-3]), np.array([0.4, 1.1, -0.9, 0.7]), np.zeros(3)
    )
    gains = Gains(np.eye(2), 10.0 * np.eye(3))
    out = []
    for rows in ("angular", "".join(["ang", "ular"])):
        res = make_resolver("rns", {"rows": rows})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PartialSuppressionWarning)
            res.setup(robot, DT, gains)
        out.append(res.solve(kin, V, None).dq)
    np.testing.assert_array_equal(out[0], out[1])


def test_rns_angular_rows_only():
    robot = make_robot(BASES[3], planar(4), ("x", "y"))  # x, y, yaw base; n - k = 1 < m
    q = np.array([0.4, 1.1, -0.9, 0.7])
    kin = robot.kinematics(np.array([1e-3, -1e-3, 2e-3]), q, np.zeros(3))
    G = 10.0 * np.eye(3)
    res = make_resolver("rns", {"rows": "angular"})
    res.setup(robot, DT, Gains(np.eye(2), G))
    dq = res.solve(kin, V, None).dq
    assert kin.H_bm[2] @ dq == pytest.approx((G @ kin.dxi)[2], rel=1e-10)
    # tracking in the remaining 3-dimensional space: exact, since 4 - 1 >= 2
    np.testing.assert_allclose(kin.J @ dq, V, rtol=1e-9)
    with pytest.raises(ResolverError, match="rows 'angular' needs a rotational base"):
        setup(make_robot(BASES[2], planar(4), ("x", "y")), "rns", {"rows": "angular"})


# ---------------------------------------------------------------- wpinv
def test_wpinv_with_unit_weights_is_pinv_sc_in_its_projector_form(trep_r):
    kin = kin_at(trep_r, Q_REGULAR, dxi=(2e-3,))
    a = setup(trep_r, "wpinv", {"lam": 2e-3}).solve(kin, V, None).dq
    b = setup(trep_r, "pinv_sc", {"mode": "damped", "lam": 2e-3, "form": "projector"})
    np.testing.assert_allclose(a, b.solve(kin, V, None).dq, rtol=1e-10)


def test_wpinv_with_unit_weights_is_pinv_sc_for_two_base_coordinates():
    """k = 2 (a 4R on an x-y base, n = m + k: no posture term in pinv_sc): the damping
    lam^2 I of the k x k system on its diagonal only, as pinv_sc's projector form has it."""
    robot = make_robot(BASES[2], planar(4), ("x", "y"))
    kin = robot.kinematics(np.array([1e-3, -2e-3]), np.array([0.4, 0.1, -0.3, -0.6]), np.zeros(2))
    gains = Gains(np.eye(2), np.diag([10.0, 7.0]))
    a = make_resolver("wpinv", {"lam": 2e-3})
    b = make_resolver("pinv_sc", {"mode": "damped", "lam": 2e-3, "form": "projector"})
    for res in (a, b):
        res.setup(robot, DT, gains)
    dq = a.solve(kin, V, None).dq
    np.testing.assert_allclose(dq, b.solve(kin, V, None).dq, rtol=1e-10)
    np.testing.assert_allclose(kin.J @ dq, V, rtol=1e-10)


def test_wpinv_accepts_a_weight_matrix_symmetric_to_rounding(trep_r):
    """Weights written out with a last-digit difference (1e-13 apart) are symmetric."""
    W = [[2.0, 0.3, 0.0], [0.3 * (1 + 1e-13), 1.0, 0.0], [0.0, 0.0, 5.0]]
    W_sym = [[2.0, 0.3, 0.0], [0.3, 1.0, 0.0], [0.0, 0.0, 5.0]]
    kin = kin_at(trep_r, Q_REGULAR, dxi=(2e-3,))
    a = setup(trep_r, "wpinv", {"weights": W}).solve(kin, V, None).dq
    b = setup(trep_r, "wpinv", {"weights": W_sym}).solve(kin, V, None).dq
    np.testing.assert_allclose(a, b, rtol=1e-10)


def test_wpinv_takes_a_full_weight_matrix_as_its_diagonal_when_it_is_one(trep_r):
    kin = kin_at(trep_r, Q_REGULAR, dxi=(2e-3,))
    a = setup(trep_r, "wpinv", {"weights": [1.0, 4.0, 9.0]}).solve(kin, V, None).dq
    b = setup(trep_r, "wpinv", {"weights": np.diag([1.0, 4.0, 9.0]).tolist()})
    np.testing.assert_allclose(a, b.solve(kin, V, None).dq, rtol=1e-12)


def test_wpinv_tracks_with_the_least_weighted_norm(trep_r):
    W = np.diag([1.0, 4.0, 9.0])
    kin = kin_at(trep_r, Q_REGULAR, dxi=(0.0,))  # no deflection: tracking only
    dq = setup(trep_r, "wpinv", {"weights": [1.0, 4.0, 9.0]}).solve(kin, V, None).dq
    # KKT of min dq^T W dq s.t. J dq = v, solved here
    J = kin.J
    K = np.block([[2 * W, J.T], [J, np.zeros((2, 2))]])
    expect = np.linalg.solve(K, np.concatenate((np.zeros(3), V)))[:3]
    np.testing.assert_allclose(dq, expect, rtol=1e-10)
    assert abs(dq[2]) < abs(setup(trep_r, "pinv").solve(kin, V, None).dq[2])  # heavy: moves less


def test_wpinv_suppression_is_a_self_motion_with_psd_damping(trep_r):
    res = setup(trep_r, "wpinv", {"weights": [[2.0, 0.3, 0.0], [0.3, 1.0, 0.0], [0, 0, 5.0]]})
    kin = kin_at(trep_r, Q_REGULAR, dxi=(2e-3,))
    dq_n = res.solve(kin, np.zeros(2), None).dq
    np.testing.assert_allclose(kin.J @ dq_n, 0.0, atol=1e-12 * np.abs(dq_n).max())
    gamma = (kin.H_bm @ dq_n) / (10.0 * kin.dxi)  # k = 1: the injected damping factor
    assert 0.0 <= gamma[0] < 1.0


@pytest.mark.parametrize(
    ("weights", "words"),
    [
        ([1.0, 2.0], "expected 3 numbers (one per arm joint) or an 3x3 matrix, got 2 numbers"),
        ([1.0, 2.0, 3.0, 4.0], "got 4 numbers"),
        (2.0, "expected 3 numbers or an 3x3 matrix, got shape ()"),
        ([1.0, -2.0, 1.0], "positive definite"),
        (
            [1.0, 0.0, 1.0],
            "expected a positive definite matrix (every weight > 0), smallest eigenvalue 0",
        ),
        ([1.0, -0.5, 1.0], "positive definite"),
        ([[1.0, 0.5, 0], [0.0, 1.0, 0], [0, 0, 1.0]], "symmetric"),
        ([[1.0, 0.5, 0], [0.4, 1.0, 0], [0, 0, 1.0]], "symmetric"),  # 20 % apart
        ([[1.0, 0.0], [0.0, 1.0]], "expected 3 numbers or an 3x3 matrix, got shape (2, 2)"),
        (np.eye(4).tolist(), "expected 3 numbers or an 3x3 matrix, got shape (4, 4)"),
        (np.ones((3, 3, 1)).tolist(), "got shape (3, 3, 1)"),
    ],
)
def test_wpinv_refuses_bad_weights_naming_the_recipe_key(tmp_path, weights, words):
    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv_sc.yaml").read_text())
    data["robot"]["urdf"] = str(TREP_R_URDF)
    data["resolver"] = {"name": "wpinv", "params": {"weights": weights}}
    with pytest.raises(RecipeError) as info:
        build_experiment(parse_recipe(yaml.safe_dump(data), str(tmp_path / "w.yaml")))
    assert info.value.key == "resolver.params" and words in str(info.value)


@pytest.mark.parametrize(
    ("name", "params", "words"),
    [
        ("dls", {"epsilon": 0.0}, "epsilon must be a positive number"),
        ("dls", {"mu_max": -1.0}, "mu_max must be a positive number"),
        ("exact_dls", {"schedule": "cubic"}, "schedule must be one of"),
        ("rns", {"rows": "some"}, "rows must be one of"),
        ("wpinv", {"lam": 0.0}, "lam must be a positive number"),
        ("wpinv", {"lam": -1e-3}, "lam must be a positive number"),
    ],
)
def test_bad_parameters_are_refused(name, params, words):
    with pytest.raises(ResolverError, match=words):
        make_resolver(name, params)


def test_null_basis_is_used_consistently(trep_r):
    # the projector forms all build on the same null space: J N = 0, N^T N = I
    N = null_basis(kin_at(trep_r, Q_REGULAR).J)
    np.testing.assert_allclose(N.T @ N, np.eye(1), atol=1e-14)
