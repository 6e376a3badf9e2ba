"""``trep-pin preview``: the kinematic rollout's figures against independent computations,
its warnings on paths made to break them, and the command on every shipped recipe."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yaml
from conftest import robot_data_file

from trep_pin.cli import main
from trep_pin.preview import NEAR_KINEMATIC, preview
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.rollout import rollout

ROOT = Path(__file__).resolve().parents[1]
RECIPES = sorted((ROOT / "recipes").glob("*.yaml"))


def _recipe(tmp_path: Path, name: str = "trep_r_pinv_sc", **changes) -> Path:
    """A shipped TREP-R recipe with an absolute URDF path and dotted ``changes``."""
    data = yaml.safe_load((ROOT / "recipes" / f"{name}.yaml").read_text())
    data["robot"]["urdf"] = str(ROOT / "robots" / "trep_r.urdf")
    for dotted, value in changes.items():
        node = data
        *parents, last = dotted.split("__")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@pytest.fixture(scope="module")
def trep_r():
    exp = build_experiment(load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml"))
    return exp, preview(exp)


def test_the_preview_is_the_rollout_and_its_margins_and_speeds(trep_r):
    exp, pv = trep_r
    r = rollout(build_experiment(load_recipe(ROOT / "recipes" / "trep_r_pinv_sc.yaml")))
    np.testing.assert_array_equal(pv.path.q, r.q)
    robot = exp.robot
    for j in range(robot.n):  # written out per joint, not with the module's expression
        lo, hi = robot.q_min[j], robot.q_max[j]
        expect = [min(q - lo, hi - q) for q in r.q[:, j]]
        np.testing.assert_allclose(pv.margin[:, j], expect, rtol=0, atol=1e-15)
        np.testing.assert_allclose(
            pv.speed_ratio[:-1, j], np.abs(r.dq_cmd[:-1, j]) / robot.dq_max[j], rtol=1e-15
        )
    # the command integrates to the joint path (no saturation on this path)
    dt = exp.simulator.control_period
    np.testing.assert_allclose(np.diff(r.q, axis=0), dt * r.dq_cmd[:-1], rtol=1e-12, atol=1e-15)
    assert not pv.warnings or {w.code for w in pv.warnings} <= {
        "kinematic_singularity",
        "algorithmic_singularity",
    }


def test_torque_estimate_is_rnea_with_the_base_at_rest(trep_r):
    exp, pv = trep_r
    robot, model = exp.robot, exp.robot.model
    data = model.createData()
    dt = exp.simulator.control_period
    dq = pv.path.dq_cmd.copy()
    assert np.isnan(dq[-1]).all() and np.isfinite(dq[:-1]).all()
    dq[-1] = dq[-2]  # the final state has no command: the servo holds the last one
    ddq = np.gradient(dq, dt, axis=0)
    for j, t in enumerate(pv.t_pass[::40]):
        i = int(round(t / dt))
        a = np.zeros(model.nv)
        a[robot.arm_v] = ddq[i]
        q_full = robot.full_q(exp.xi_eq, pv.path.q[i])
        tau = pin.rnea(model, data, q_full, np.zeros(model.nv), a)[robot.arm_v]
        np.testing.assert_allclose(pv.tau[40 * j], tau, rtol=1e-9, atol=1e-12)
    assert np.all(pv.torque_ratio <= np.abs(pv.tau).max() / robot.tau_max.min() + 1e-12)


def test_a_path_still_moving_at_the_end_has_no_torque_spike_there(tmp_path):
    """The run ends mid-circle: the final state's missing command once read as the joints
    stopping within 1 ms, a torque estimate of H_m dq/dt there (a false effort warning)."""
    exp = build_experiment(load_recipe(_recipe(tmp_path, simulation__duration=1.0)))
    pv = preview(exp)
    assert np.abs(pv.path.dq_cmd[-2]).max() > 0.1  # still moving [rad/s]
    assert pv.t_pass[-1] == pytest.approx(1.0)
    before = np.abs(pv.tau[:-1]).max(axis=0)
    np.testing.assert_array_less(np.abs(pv.tau[-1]), 1.5 * before)
    assert not any(w.code == "effort" for w in pv.warnings)


def test_inverse_condition_and_crossings_against_numpy(trep_r):
    exp, pv = trep_r
    robot, dt = exp.robot, exp.simulator.control_period
    for j in range(0, len(pv.t_pass), 50):
        i = int(round(pv.t_pass[j] / dt))
        J = robot.kinematics(exp.xi_eq, pv.path.q[i]).J
        s = np.linalg.svd(J, compute_uv=False)
        assert pv.inverse_condition[j] == pytest.approx(s.min() / s.max(), rel=1e-12)
    det = pv.path.det_Jvs
    changes = int(np.sum(np.sign(det[1:]) != np.sign(det[:-1])))
    assert pv.figures()["det_Jvs_sign_changes"] == changes == 2  # Fig. 2: twice on the circle


def test_a_narrowed_joint_limit_is_warned_with_its_joint_and_time(tmp_path):
    # joint3 goes from -60 deg down to about -115 deg on the circle: a limit at -90 deg is passed
    path = _recipe(tmp_path, robot__joint_limits={"joint3": [math.radians(-90), 2.618]})
    pv = preview(build_experiment(load_recipe(path)))
    warned = [w for w in pv.warnings if w.code == "joint_limit"]
    assert len(warned) == 1 and "joint3 passes its lower limit -90.0 deg" in warned[0].message
    i = int(np.flatnonzero(pv.path.q[:, 2] < math.radians(-90))[0])
    assert f"at t = {pv.path.t[i]:.2f} s" in warned[0].message
    assert pv.figures()["min_margin"]["joint3"] < 0


def test_a_joint_within_the_limit_band_is_warned_as_the_run_would(tmp_path):
    """trep_r_qp's rollout holds joint 2 0.5 mrad from its -150 deg limit, inside the 1 mrad
    band where the run counts it at the limit (joint_limit, 0.39 s): the preview showed a
    0.0 deg margin and no warning. A joint that stays outside the band is not warned."""
    pv = preview(build_experiment(load_recipe(ROOT / "recipes" / "trep_r_qp.yaml")))
    (w,) = [w for w in pv.warnings if w.code == "joint_limit"]
    band = pv.experiment.validity.limit_band
    near = pv.margin[:, 1] <= band
    assert pv.margin.min() >= 0 and near.any() and not (pv.margin[:, [0, 2]] <= band).any()
    i = int(np.flatnonzero(near)[0])
    assert w.message.startswith("joint2 comes within 0.057 deg of its lower limit -150.0 deg")
    assert f"at t = {pv.path.t[i]:.2f} s" in w.message
    wide = _recipe(tmp_path, "trep_r_qp", validity={"limit_band": 1e-4})
    pv = preview(build_experiment(load_recipe(wide)))
    assert [w for w in pv.warnings if w.code == "joint_limit"] == []


def test_a_resolver_that_raises_in_the_rollout_is_its_error_with_its_time(tmp_path, capsys):
    """A bug in the resolver's code: its own error with its traceback, exit status 1 as a
    run it stops (it was exit status 2, bad input, and no traceback); the recipes after it
    are previewed, as run runs them, and the error shown at the end."""
    (tmp_path / "buggy.py").write_text(
        "from trep_pin.resolvers import Pinv\n"
        "class Buggy(Pinv):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        if ref.t > 0.5:\n"
        "            raise ZeroDivisionError('oops')\n"
        "        return super().solve(kin, v_ref, ref)\n"
    )
    path = _recipe(tmp_path, "trep_r_pinv", resolver={"name": "buggy.py:Buggy"})
    after = _recipe(tmp_path, "trep_r_pinv_sc")
    with pytest.raises(ZeroDivisionError, match="oops") as info:
        main(["preview", str(path), str(after), "--out", str(tmp_path / "p"), "--no-recording"])
    (note,) = info.value.__notes__
    assert note.startswith(f"trep-pin: {path}: in the rollout: ")
    assert "Buggy.solve() raised ZeroDivisionError at t = 0.501 s: oops" in note
    assert info.traceback[-1].name == "solve"  # where it was raised, in the user's file
    assert [p.name for p in (tmp_path / "p").iterdir()] == ["preview-trep_r_pinv_sc"]
    assert "trep_r_pinv: FAILED - Buggy.solve() raised ZeroDivisionError" in capsys.readouterr().out


def test_a_resolver_that_returns_no_command_in_the_rollout_is_one_line(tmp_path, capsys):
    (tmp_path / "wrong.py").write_text(
        "from trep_pin.resolvers import Pinv\n"
        "class Wrong(Pinv):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        return None if ref.t > 0.5 else super().solve(kin, v_ref, ref)\n"
    )
    path = _recipe(tmp_path, "trep_r_pinv", resolver={"name": "wrong.py:Wrong"})
    assert main(["preview", str(path), "--out", str(tmp_path / "p"), "--no-recording"]) == 1
    err = capsys.readouterr().err
    assert err.startswith(f"trep-pin: error: {path}: in the rollout: resolver Wrong.solve() ")
    assert "Traceback" not in err


def test_a_path_out_of_reach_warns_of_the_singularity_and_the_tracking(tmp_path):
    # a line to 0.33 m from the base, beyond TREP-R's 0.3 m of links (inside the 0.35 m
    # bound the recipe check refuses beyond): the arm stretches out
    path = _recipe(
        tmp_path,
        "trep_r_pinv",
        path={"type": "line", "end": [-0.33, 0.0], "duration": 4.0},
    )
    pv = preview(build_experiment(load_recipe(path)))
    codes = {w.code for w in pv.warnings}
    assert {"kinematic_singularity", "tracking"} <= codes
    assert pv.figures()["min_inverse_condition"] < NEAR_KINEMATIC
    assert pv.position_error.max() > 0.03  # 3 cm beyond the links
    tracking = next(w for w in pv.warnings if w.code == "tracking")
    assert "out of the arm's reach" in tracking.message or "speed limits" in tracking.message


def test_a_path_faster_than_the_joints_warns_of_their_speed(tmp_path):
    path = _recipe(tmp_path, path__duration=0.3, simulation__duration=0.5)
    pv = preview(build_experiment(load_recipe(path)))
    speed = [w for w in pv.warnings if w.code == "joint_speed"]
    assert speed and pv.figures()["saturated_fraction"] > 0
    assert max(pv.figures()["max_speed_ratio"].values()) > 1.0


def test_a_command_that_becomes_non_finite_is_warned_with_its_time(tmp_path, capsys):
    """A resolver that returns nan from t = 0.1 s: the rollout stops there, and the preview
    says so rather than "no warnings"."""
    (tmp_path / "nan_later.py").write_text(
        "import numpy as np\n"
        "from trep_pin import Resolution, Resolver\n"
        "from trep_pin.resolvers import pinv_apply\n"
        "class NanLater(Resolver):\n"
        "    def solve(self, kin, v_ref, ref):\n"
        "        dq = pinv_apply(kin.J, v_ref)\n"
        "        return Resolution(dq * np.nan if ref.t >= 0.1 else dq)\n"
    )
    path = _recipe(tmp_path, resolver={"name": "nan_later.py:NanLater"})
    pv = preview(build_experiment(load_recipe(path)))
    assert pv.path.non_finite_at == pytest.approx(0.1, abs=1e-12)
    assert pv.path.t[-1] == pv.path.non_finite_at
    assert pv.figures()["non_finite_at"] == pv.path.non_finite_at
    assert [w.code for w in pv.warnings][0] == "non_finite_command"
    assert pv.warnings[0].message.startswith(
        "the resolver's command became non-finite at t = 0.100 s: the rollout stops there "
        "(the figures cover 0.100 s of 8 s)"
    )
    assert main(["preview", str(path), "--out", str(tmp_path), "--no-recording"]) == 0
    out = capsys.readouterr().out
    assert "warning non_finite_command: the resolver's command became non-finite" in out
    assert "no warnings" not in out
    data = json.loads((tmp_path / "preview-trep_r_pinv_sc" / "preview.json").read_text())
    assert data["warnings"][0]["code"] == "non_finite_command"
    clean = preview(build_experiment(load_recipe(_recipe(tmp_path))))
    assert clean.path.non_finite_at is None and clean.figures()["non_finite_at"] is None
    assert "non_finite_command" not in {w.code for w in clean.warnings}


@pytest.mark.parametrize("recipe", RECIPES, ids=[r.stem for r in RECIPES])
def test_preview_command_on_every_shipped_recipe(recipe, tmp_path, capsys):
    urdf = yaml.safe_load(recipe.read_text())["robot"]["urdf"]
    if urdf.startswith("package://"):
        robot_data_file(urdf)  # skips without the robots extra
    assert main(["preview", str(recipe), "--out", str(tmp_path), "--no-recording"]) == 0
    out = capsys.readouterr().out
    name = load_recipe(recipe).name
    folder = tmp_path / f"preview-{name}"
    data = json.loads((folder / "preview.json").read_text())
    assert (folder / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert data["recipe"] == name and data["figures"]["steps"] > 1
    assert "| joint |" in out and f"preview-{name}" in out
    for w in data["warnings"]:
        assert f"warning {w['code']}: {w['message']}" in out


def test_preview_shows_the_scale_free_parameters_it_would_choose(tmp_path, capsys):
    """``lam`` left to its default: 0.2 |det J_vs| at the start, in the table and the JSON;
    an absolute ``lam`` is not repeated."""
    path = _recipe(tmp_path, resolver__params={"mode": "damped"})
    assert main(["preview", str(path), "--out", str(tmp_path), "--no-recording"]) == 0
    exp = build_experiment(load_recipe(path))
    det0 = exp.robot.kinematics(exp.xi_eq, exp.q0, exp.xi_eq).det_Jvs
    data = json.loads((tmp_path / "preview-trep_r_pinv_sc" / "preview.json").read_text())
    assert data["figures"]["resolved_params"]["lam"] == pytest.approx(0.2 * abs(det0), rel=1e-12)
    assert "parameters from the arm's scales at the start: lam = " in capsys.readouterr().out
    absolute = _recipe(tmp_path, resolver__params={"mode": "damped", "lam": 3e-5})
    assert main(["preview", str(absolute), "--out", str(tmp_path / "a"), "--no-recording"]) == 0
    assert "parameters from the arm's scales" not in capsys.readouterr().out


def test_preview_writes_a_recording_of_the_rollout(tmp_path):
    assert (
        main(["preview", str(ROOT / "recipes" / "trep_r_pinv_sc.yaml"), "--out", str(tmp_path)])
        == 0
    )
    rrd = tmp_path / "preview-trep_r_pinv_sc" / "recording.rrd"
    assert rrd.is_file() and rrd.stat().st_size > 10_000


def test_the_preview_recordings_final_state_keeps_the_joints_moving(tmp_path):
    """The rollout's final state has no command: the recording's trajectory once took it
    as zero, the joint speeds dropping to 0 at the end of a path still moving; they hold
    the last command (the ideal servo), the final command is nan as a run's."""
    from trep_pin.preview.outputs import as_trajectory

    exp = build_experiment(load_recipe(_recipe(tmp_path, simulation__duration=1.0)))
    pv = preview(exp)
    tr = as_trajectory(pv)
    assert np.isnan(tr.dq_cmd[-1]).all() and np.isfinite(tr.dq_cmd[:-1]).all()
    np.testing.assert_array_equal(tr.dq[-1], tr.dq[-2])
    assert np.abs(tr.dq[-1]).max() > 0.1  # still moving [rad/s]


def test_a_base_mode_past_the_control_rates_nyquist_frequency_is_warned(tmp_path):
    """A 1e8 N/m base under TREP-R (1.46 kHz with the arm held, 500 Hz Nyquist at 1 ms):
    the preview says base_unresolved, as the run will; the paper's base does not."""
    (tmp_path / "stiff").mkdir()
    stiff = _recipe(tmp_path / "stiff", robot__base__stiffness=1e8)
    (w,) = [w for w in preview(build_experiment(load_recipe(stiff))).warnings
            if w.code == "base_unresolved"]  # fmt: skip
    assert "1459 Hz with the arm held" in w.message and "(500 Hz)" in w.message
    plain = preview(build_experiment(load_recipe(_recipe(tmp_path))))
    assert "base_unresolved" not in {w.code for w in plain.warnings}


def test_the_preview_recording_shows_no_deflection_it_did_not_simulate(tmp_path):
    """A kinematic rollout holds the base at its equilibrium: its recording once drew a flat
    'Base deflection [mm], peak 0' (perfect suppression, to the eye), a wall time of 0.00 s
    and a ``--check-convergence`` that preview has not.  It draws no deflection and says
    why; a run's recording keeps all three (tests/test_recording.py)."""
    from test_recording import _temporal_rows, _text

    from trep_pin.preview.outputs import as_trajectory
    from trep_pin.recording import write_recording
    from trep_pin.recording.run_plots import run_plot_views

    exp = build_experiment(load_recipe(_recipe(tmp_path, simulation__duration=0.5)))
    tr = as_trajectory(preview(exp))
    assert not tr.dynamics
    title = str(run_plot_views(tr, exp)[0].name)
    assert title.startswith("Base deflection") and "not simulated" in title and "peak" not in title
    path = tmp_path / "preview.rrd"
    write_recording(path, tr, exp, status="preview")
    rows, _, _ = _temporal_rows(path)
    assert "/plots/base_deflection" not in rows and rows["/plots/tracking_error"] == tr.t.shape[0]
    status = _text(path, "/docs/status")
    assert "kinematic rollout" in status and "no integration to check" in status
    assert "--check-convergence" not in status and "wall time" not in status
    assert "max |Δξ|" not in status and "rolled out: 0.500 s" in status
