"""Scale-free defaults (trep_pin.resolvers.scales): one default for every arm.

* The defining property: with its relative defaults a resolver's command does
  not change when the arm's inertia coupling is scaled (``H_bm`` and the
  suppression target ``G_b dxi`` by the same factor, as for an arm ``c``
  times as heavy with a gain ``c`` times as large), where an absolute ``lam``
  or ``w_vs`` would act ``c`` times more or less.
* The relative parameters fixed once per run, from its start.
* The paper's TREP-R circle and the vertical 3R with the defaults alone (the
  arm recipes are checked in tests/test_arm_recipes.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import ROOT
from test_redundancy import configurations, robots  # noqa: F401 - a fixture

from trep_pin.job import simulate_recipe
from trep_pin.paths import Reference
from trep_pin.recipe import load_recipe
from trep_pin.resolvers import Gains, make_resolver

DT = 1e-3


def scaled(kin, c: float):
    """``kin`` with the inertia coupling ``c`` times larger (``J_vs`` and its determinant
    with it)."""
    H_bm = c * kin.H_bm
    if kin.J_vs is None:
        return kin._replace(H_bm=H_bm)
    J_vs = np.vstack((kin.J, H_bm))
    return kin._replace(H_bm=H_bm, J_vs=J_vs, det_Jvs=float(np.linalg.det(J_vs)))


def command(name, params, robot, kin, c: float):
    """One step at ``scaled(kin, c)`` with ``G_b = 10 c``, after a first step there."""
    res = make_resolver(name, params)
    res.setup(robot, DT, Gains(np.eye(robot.m), 10.0 * c * np.eye(robot.k)))
    res.reset()
    k = scaled(kin, c)
    v = np.linspace(0.02, -0.01, robot.m)
    return res.solve(k, v, Reference(0.0, k.p, v)).dq


CASES = [
    ("pinv_sc", {}),
    ("pinv_sc", {"form": "projector"}),
    ("qp", {}),
    ("qp", {"tracking": "hard"}),
    ("qp", {"suppression": "total"}),
]


@pytest.mark.parametrize("nmk", [(3, 2, 1), (4, 2, 2), (5, 2, 2)], ids=str)
@pytest.mark.parametrize(("name", "params"), CASES, ids=lambda c: str(c))
def test_the_defaults_do_not_see_the_scale_of_the_inertia_coupling(robots, nmk, name, params):  # noqa: F811
    robot = robots[nmk]
    xi, q = next(configurations(robot, 1))
    kin = robot.kinematics(xi, q)._replace(dxi=np.linspace(1e-3, -2e-3, robot.k))
    base = command(name, params, robot, kin, 1.0)
    for c in (1e-6, 1e-3, 30.0):  # a millionth: w_vs = eps / lam^2 is 1e12 times larger
        np.testing.assert_allclose(command(name, params, robot, kin, c), base, rtol=1e-7,
                                   atol=1e-10 * np.abs(base).max())  # fmt: skip
    # an absolute parameter sees the scale: on an arm 1000 times lighter it all but
    # gives up the suppression
    absolute = {"pinv_sc": {"lam": 1e-4}, "qp": {"w_vs": 1.0, "epsilon": 1e-4}}[name]
    a1 = command(name, {**params, **absolute}, robot, kin, 1.0)
    light = command(name, {**params, **absolute}, robot, kin, 1e-3)
    assert np.abs(light - a1).max() > 1e-2 * np.abs(a1).max()


def test_a_relative_lam_is_fixed_at_the_first_step_and_forgotten_by_reset(robots):  # noqa: F811
    robot = robots[(3, 2, 1)]
    configs = configurations(robot, 2)
    k1, k2 = (robot.kinematics(xi, q) for xi, q in configs)
    res = make_resolver("pinv_sc")
    res.setup(robot, DT, Gains(np.eye(2), 10.0 * np.eye(1)))
    assert res.resolved() == {}
    v = np.array([0.01, 0.0])
    res.solve(k1, v, Reference(0.0, k1.p, v))
    lam = res.resolved()["lam"]
    assert lam == pytest.approx(0.2 * abs(k1.det_Jvs), rel=1e-12)
    res.solve(k2, v, Reference(0.001, k2.p, v))
    assert res.resolved()["lam"] == lam  # the same law for the whole run
    res.reset()
    res.solve(k2, v, Reference(0.0, k2.p, v))
    assert res.resolved()["lam"] == pytest.approx(0.2 * abs(k2.det_Jvs), rel=1e-12)


def test_a_start_at_an_algorithmic_singularity_asks_for_an_absolute_lam(robots):  # noqa: F811
    from trep_pin.exceptions import ResolverError

    robot = robots[(3, 2, 1)]
    xi, q = next(configurations(robot, 1))
    kin = robot.kinematics(xi, q)._replace(det_Jvs=0.0)
    res = make_resolver("pinv_sc")
    res.setup(robot, DT, Gains(np.eye(2), 10.0 * np.eye(1)))
    with pytest.raises(ResolverError, match="algorithmic singularity.*give lam"):
        res.solve(kin, np.zeros(2), Reference(0.0, kin.p, np.zeros(2)))


@pytest.fixture(scope="module", params=["trep_r_pinv_sc", "vertical_3r_pinv_sc"])
def default_runs(request):
    recipe = load_recipe(ROOT / "recipes" / f"{request.param}.yaml")
    out = {}
    for name in ("pinv", "pinv_sc", "qp"):
        variant = recipe.with_overrides({"resolver.name": name, "resolver.params": {}})
        out[name] = simulate_recipe(variant, check_convergence=False)
    return out


def test_the_defaults_suppress_the_paper_s_circle_tenfold(default_runs):
    """``pinv`` diverges on this circle (TREP-R and the vertical 3R); ``pinv_sc`` and ``qp``
    with nothing but their names complete it, late RMS deflection at least 10x lower,
    tracking within 5 mm, no saturation."""
    pinv = default_runs["pinv"].summary
    assert pinv["diverged"]
    for name in ("pinv_sc", "qp"):
        run = default_runs[name]
        s = run.summary
        assert s["completed"], name
        assert s["rms_xi_last_2s"] < 0.1 * pinv["rms_xi_last_2s"], name
        assert s["max_e_track"] < 5e-3, name
        codes = {w.code for w in run.warnings}
        assert not codes & {"command_saturated", "torque_saturated", "tracking_lost"}, name
        assert set(s["resolved_params"]) == ({"lam"} if name == "pinv_sc" else {"w_vs", "epsilon"})
