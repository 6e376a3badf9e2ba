"""Files of a run (trep_pin.outputs): ``timeseries.csv`` reads right whatever the names.

Joint names come from the URDF and diagnostic names from resolvers; a comma,
a quote or a line end in one must not shift the columns after it.
"""

from __future__ import annotations

import csv
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from conftest import Q0, TREP_R_URDF

from trep_pin.experiment import Experiment
from trep_pin.outputs import csv_columns, csv_header, write_csv
from trep_pin.paths import Hold
from trep_pin.resolvers import Resolution, Resolver, pinv_apply
from trep_pin.robot import Robot
from trep_pin.run import simulate
from trep_pin.simulation import Simulator
from trep_pin.task import Task

ODD_NAMES = ["joint2,elbow", 'say "hi"', "two\nlines", "semi;colon", "é"]


class Diagnosing(Resolver):
    """``J⁺ v_ref`` with diagnostics named as badly as names can be."""

    def solve(self, kin, v_ref, ref):
        dq = pinv_apply(kin.J, v_ref)
        return Resolution(dq, {name: float(i) for i, name in enumerate(ODD_NAMES)})


@pytest.fixture
def odd_run(tmp_path):
    """A 20-step run of TREP-R whose joint 2 is named 'joint2,elbow'."""
    root = ET.parse(TREP_R_URDF).getroot()
    next(j for j in root.iter("joint") if j.get("name") == "joint2").set("name", "joint2,elbow")
    path = tmp_path / "odd.urdf"
    path.write_text(ET.tostring(root, encoding="unicode"))
    robot = Robot.from_urdf(path, ["base_x"], Task("tip", ("x", "y")))
    hold = Hold(robot.tip_position(np.zeros(1), Q0), 0.02)
    exp = Experiment(robot, hold, Diagnosing(), 10.0, 10.0, Q0, 0.02, Simulator(robot))
    return simulate(exp)


def test_csv_header_quotes_only_what_needs_it():
    assert csv_header(["t", "xi_base_x"]) == "t,xi_base_x"
    assert csv_header(["q_a,b", 'q_"c"', "d\ne"]) == '"q_a,b","q_""c""","d\ne"'


@pytest.mark.parametrize("rows", [0, 1, 2])
def test_timeseries_of_a_run_that_ended_at_its_start_has_its_rows(tmp_path, odd_run, rows):
    """No row (the header alone), one row (a run that ended at its first step), two."""
    odd_run.count = rows
    odd_run.trim()
    path = tmp_path / "timeseries.csv"
    write_csv(path, odd_run)
    with path.open(newline="") as fh:
        lines = list(csv.reader(fh))
    assert lines[0] == [name for name, _ in csv_columns(odd_run)]
    assert len(lines) == 1 + rows
    for i, row in enumerate(lines[1:]):
        assert float(row[0]) == pytest.approx(odd_run.t[i], abs=1e-12)


def test_timeseries_columns_read_right_with_odd_joint_and_diagnostic_names(tmp_path, odd_run):
    path = tmp_path / "timeseries.csv"
    write_csv(path, odd_run)
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    columns = csv_columns(odd_run)
    header = rows[0]
    assert header == [name for name, _ in columns]
    assert "q_joint2,elbow" in header and "diag_two\nlines" in header
    assert all(len(r) == len(header) for r in rows[1:]) and len(rows) == 1 + odd_run.count
    table = {name: [r[i] for r in rows[1:]] for i, name in enumerate(header)}
    for name, column in columns:
        written = np.array([float(v) if v else np.nan for v in table[name]])
        np.testing.assert_allclose(written, column, rtol=1e-8, equal_nan=True)
    for i, name in enumerate(ODD_NAMES):  # each diagnostic in its own column
        assert {float(v) for v in table[f"diag_{name}"][:-1]} == {float(i)}


def _percent_g(table: np.ndarray) -> bytes:
    """The text ``timeseries.csv`` had, written with Python's ``%`` row by row."""
    rows = (",".join("" if v != v else f"{v:.9g}" for v in row) for row in table.tolist())
    return "".join(r + "\n" for r in rows).encode()


def test_format_table_writes_what_percent_g_writes():
    """Every cell is ``"%.9g" % value`` (nan empty): edge cases, ties, carries, exponents,
    over more than one chunk (:data:`~trep_pin.csvtext.CHUNK_CELLS`)."""
    from trep_pin.csvtext import format_table

    edge = [0.0, -0.0, 1.0, -1.0, 1000.0, 1e9, 999999999.5, 999999999.4, 123456789.5, 1e-4]
    edge += [1e-5, 9.9999999995e-5, 0.5, 1e30, 1e31, 1e-30, 1e-31, np.inf, -np.inf, np.nan]
    edge += [1.5e-5, 1234.5, 99999999.97, 1e100, 5e-324, 123456789012.0, 0.1, 2.5, 1e-100]
    # a tie of nine digits that carries to the next power of ten (the double below it)
    edge += [999.9999995, 9.999999995e24, 9.999999995e-17, -9.999999995e-5, 99999999.95]
    rng = np.random.default_rng(7)
    powers = 10.0 ** rng.integers(-32, 32, 6000)  # each side of a power of ten, at ties
    powers *= 1 + rng.choice([-1, 1], 6000) * rng.choice([1e-9, 5e-9, 5e-10, 1e-16], 6000)
    values = np.concatenate(
        [
            edge,
            powers,
            rng.standard_normal(6000) * 10.0 ** rng.integers(-40, 40, 6000),
            rng.standard_normal(6000),
            np.round(rng.standard_normal(6000), 3),
            rng.integers(-1000, 1000, 6000).astype(float),
        ]
    )
    table = values[: values.size // 9 * 9].reshape(-1, 9)
    assert format_table(table) == _percent_g(table)
    assert format_table(table[:, :1]) == _percent_g(table[:, :1])


def test_timeseries_text_is_percent_g_of_the_columns(tmp_path, odd_run):
    path = tmp_path / "timeseries.csv"
    write_csv(path, odd_run)
    columns = csv_columns(odd_run)
    table = np.column_stack([np.asarray(c, dtype=float) for _, c in columns])
    header = (csv_header([name for name, _ in columns]) + "\n").encode()
    assert path.read_bytes() == header + _percent_g(table)


def test_an_empty_trajectory_writes_the_header_alone(tmp_path, odd_run):
    from trep_pin.trajectory import Trajectory

    empty = Trajectory.allocate(odd_run.robot, 0)
    path = tmp_path / "empty.csv"
    write_csv(path, empty)
    header = csv_header([name for name, _ in csv_columns(empty)])
    assert path.read_text() == header + "\n"


def test_columns_without_values_and_rows_without_a_command_are_empty_cells(tmp_path):
    """The 4R on a one-axis base: J_vs is 3 x 4, so det_Jvs has no value in any row; the
    final state's row has no command. Every other cell is a number."""
    from conftest import ROOT

    from trep_pin.mount import Mount, mount
    from trep_pin.resolvers import Pinv

    base = Mount(("x",), stiffness=200.0, damping=0.4, mass=0.5, inertia=[1e-3] * 3)
    robot = mount(ROOT / "robots" / "planar_4r.urdf", base, Task("tip", ("x", "y")))
    q0 = np.radians([117.0, -40.0, -35.0, -25.0])
    hold = Hold(robot.tip_position(np.zeros(1), q0), 0.01)
    tr = simulate(Experiment(robot, hold, Pinv(), 10.0, 10.0, q0, 0.01, Simulator(robot)))
    path = tmp_path / "timeseries.csv"
    write_csv(path, tr)
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    assert len(body) == tr.count == 11
    for j, name in enumerate(header):
        cells = [row[j] for row in body]
        if name == "det_Jvs":
            assert cells == [""] * 11
        elif name.startswith(("dq_cmd_", "dq_res_", "diag_")):
            assert cells[-1] == "" and all(c != "" for c in cells[:-1]), name
            np.testing.assert_allclose([float(c) for c in cells[:-1]],
                                       dict(csv_columns(tr))[name][:-1], rtol=5e-9)  # fmt: skip
        else:
            assert all(c != "" for c in cells), name


def deflection_rows(units: list[str]) -> list[dict]:
    return [{"recipe": f"r{i}", "resolver": "Pinv()", "status": "completed", "warnings": [],
             "t_end": 1.0, "max_abs_xi": 1e-3, "rms_xi_last_2s": 1e-4, "max_e_track": 2e-3,
             "rms_e_track": 1e-3, "det_Jvs_sign_changes": 1, "max_abs_dq_cmd": 1.5,
             "deflection_unit": unit} for i, unit in enumerate(units)]  # fmt: skip


@pytest.mark.parametrize(
    "units, shown", [(["m"], "mm"), (["rad", "rad"], "mrad"), (["m, rad"], "mm, mrad")]
)
def test_summary_table_says_the_deflection_unit(units, shown):
    from trep_pin.outputs import summary_table

    lines = summary_table(deflection_rows(units)).splitlines()
    assert f"max \\|Δξ\\| [{shown}] | rms Δξ last 2 s [{shown}]" in lines[0]
    assert lines[2].split(" | ")[4:6] == ["1", "0.1"]


def test_summary_table_names_each_rows_unit_where_they_differ():
    from trep_pin.outputs import summary_table

    summaries = deflection_rows(["m", "rad", "m, rad"])
    summaries[1]["rms_xi_last_2s"] = None
    lines = summary_table(summaries).splitlines()
    assert "| max \\|Δξ\\| | rms Δξ last 2 s | max e [mm] |" in lines[0]
    assert "mrad" not in lines[0]
    cells = [line.split(" | ")[4:6] for line in lines[2:]]
    assert cells == [["1 mm", "0.1 mm"], ["1 mrad", "-"], ["1 mm, mrad", "0.1 mm, mrad"]]


def test_cells_summary_file_and_warning_lines(tmp_path):
    from trep_pin.outputs import csv_cell, warning_lines, write_summary

    assert [csv_cell(v) for v in (None, float("nan"), True, False, 0.1, 3, "a")] == [
        "", "", "true", "false", "0.1", "3", "a"]  # fmt: skip
    assert csv_cell(np.float64(2.5)) == "2.5" and csv_cell(np.int64(4)) == "4"
    write_summary(tmp_path / "s.json", {"a": 1.0, "b": [float("inf"), 2]})
    assert (
        tmp_path / "s.json"
    ).read_text() == '{\n  "a": 1.0,\n  "b": [\n    null,\n    2\n  ]\n}\n'
    runs = [{"recipe": "r1", "warnings": [{"code": "joint_limit", "message": "joint2 0.4 s"}]},
            {"recipe": "r2", "warnings": None}, {"recipe": "r3"}]  # fmt: skip
    assert warning_lines(runs) == ["- **r1**: `joint_limit`: joint2 0.4 s"]


def test_summary_table_rows_name_the_resolver_and_its_mode():
    from trep_pin.outputs import summary_table

    common = {"status": "completed", "t_end": 8.0, "max_abs_xi": 1.02e-3,
              "rms_xi_last_2s": 2.46e-4, "max_e_track": 9.4e-4, "rms_e_track": 1.72e-4,
              "det_Jvs_sign_changes": 1, "max_abs_dq_cmd": 3.18}  # fmt: skip
    rows = [
        {"recipe": "a", "resolver": "PinvSC(mode='damped', lam=3e-05)", "warnings": [], **common},
        {"recipe": "b", "resolver": "QP(w_track=1.0)", **common, "status": "diverged",
         "warnings": [{"code": "joint_limit"}], "det_Jvs_sign_changes": None},
    ]  # fmt: skip
    lines = summary_table(rows).splitlines()
    assert lines[1] == "|---|---|---|---|---|---|---|---|---|---|"
    assert (
        lines[2]
        == "| a | PinvSC damped | completed | 8.00 | 1.02 | 0.246 | 0.94 | 0.172 | 1 | 3.18 |"
    )
    assert (
        lines[3]
        == "| b | QP | diverged (joint_limit) | 8.00 | 1.02 | 0.246 | 0.94 | 0.172 | - | 3.18 |"
    )


def test_figures_table_is_narrow_and_names_units_as_the_summary_table_does():
    from trep_pin.outputs import figures_table

    same = figures_table(deflection_rows(["m", "m"]), label="recipe").splitlines()
    assert (
        same[0]
        == "| recipe | max \\|Δξ\\| [mm] | rms Δξ, last 2 s [mm] | max e [mm] | rms e [mm] |"
    )
    assert same[2] == "| r0 | 1 | 0.1 | 2 | 1 |" and same[-3] == "- **r1**: completed"
    mixed = figures_table(deflection_rows(["m", "rad"]), label="recipe").splitlines()
    assert "| max \\|Δξ\\| | rms Δξ, last 2 s |" in mixed[0]
    assert mixed[3] == "| r1 | 1 mrad | 0.1 mrad | 2 | 1 |"


def test_deflection_units_shown_in_milli_and_an_empty_table():
    """m -> mm, rad -> mrad, a mixed base's "m, rad" -> "mm, mrad"; a table of no runs is
    its header alone, without a deflection unit (none is shared)."""
    from trep_pin.outputs import milli, summary_table

    assert [milli(u) for u in ("m", "rad", "m, rad")] == ["mm", "mrad", "mm, mrad"]
    head, rule = summary_table([]).splitlines()
    assert "max \\|Δξ\\| |" in head and "rms Δξ last 2 s |" in head and "[mm]" in head
    assert rule == "|" + "---|" * 10


def test_figures_table_says_why_and_when_a_run_stopped():
    """The viewer's table shows a failed run's figures: its line says they are of the part
    it ran, with its reason."""
    from trep_pin.outputs import figures_table

    rows = deflection_rows(["m", "m"])
    # a completed run's reason is "completed" (summary.json's), its status a string of its own
    rows[0] |= {"status": "".join(["comp", "leted"]), "reason": "completed"}
    rows[1] |= {"status": "failed", "reason": "ValueError at t = 1.000 s: bug in my resolver"}
    lines = figures_table(rows, label="recipe").splitlines()
    assert lines[-4] == "- **r0**: completed"
    assert lines[-3] == "- **r1**: failed — ValueError at t = 1.000 s: bug in my resolver"


def test_figures_table_says_whether_the_runs_convergence_was_checked():
    """No check: a line says so under the runs; a check: each run's line says how it came
    out (a run found not converged carries the warning's code instead)."""
    from trep_pin.outputs import figures_table

    rows = deflection_rows(["m", "m"])
    assert figures_table(rows, label="recipe").splitlines()[-2:] == [
        "",
        "Convergence not checked (`--check-convergence`).",
    ]
    rows[0] |= {"convergence": {"converged": True, "reference": "rk4"}}
    rows[1] |= {
        "status": "interrupted",
        "reason": "Ctrl-C",
        "convergence": {"converged": None, "reason": "the reference run was interrupted"},
    }
    lines = figures_table(rows, label="recipe").splitlines()
    assert lines[-2:] == [
        "- **r0**: completed; converged",
        "- **r1**: interrupted — Ctrl-C; convergence not checked (the reference run was "
        "interrupted)",
    ]
    rows[0] |= {"convergence": {"converged": False}, "warnings": [{"code": "not_converged"}]}
    assert figures_table(rows, label="recipe").splitlines()[-2] == (
        "- **r0**: completed (not_converged)"
    )


def test_a_figure_label_says_a_completed_run_with_warnings_is_not_clean():
    """The legend of compare.png and the report's figures: the codes under the label of a
    run that completed with warnings, each once; a clean or stopped run keeps its label
    (the figure marks a stopped one itself)."""
    from trep_pin.outputs import figure_label

    warned = {"status": "completed", "warnings": [{"code": "joint_limit"}] * 2
              + [{"code": "torque_saturated"}]}  # fmt: skip
    assert figure_label("exact", warned) == "exact\n(not clean: joint_limit, torque_saturated)"
    assert figure_label("pinv_sc", {"status": "completed", "warnings": []}) == "pinv_sc"
    stopped = {"status": "diverged", "warnings": [{"code": "tracking_lost"}]}
    assert figure_label("pinv", stopped) == "pinv"
    # summary.json's status read back is a string of its own, not the literal
    read_back = dict(warned, status="".join(["comp", "leted"]))
    assert figure_label("exact", read_back).endswith("(not clean: joint_limit, torque_saturated)")


def test_a_figures_convergence_note_counts_the_runs_checked():
    from trep_pin.outputs import convergence_note

    unchecked = {"convergence": None}
    converged = {"convergence": {"converged": True}}
    failed = {"convergence": {"converged": False}}
    cut = {"convergence": {"converged": None, "reason": "the reference run was interrupted"}}
    assert convergence_note([unchecked, unchecked]) == (
        "convergence not checked (--check-convergence)"
    )
    assert convergence_note([cut]) == "convergence not checked (--check-convergence)"
    assert convergence_note([converged, failed]) == (
        "convergence checked against a reference integration"
    )
    assert convergence_note([converged, cut, unchecked]) == "convergence checked for 1 of 3 runs"
    assert convergence_note([converged] * 300) == (  # beyond the small integers
        "convergence checked against a reference integration"
    )


def test_a_pipe_in_a_name_stays_in_its_cell_and_a_short_run_shows_its_end():
    """name: 'a|b' split its row of the printed table and comparison.md into one column
    more; a 0.02 s run's end read 0.00 s."""
    from trep_pin.outputs import figures_table, summary_table

    (row,) = deflection_rows(["m"])
    row.update(recipe="a|b", run="a|b", t_end=0.02)
    line = summary_table([row]).splitlines()[2]
    assert line.startswith("| a\\|b | Pinv | completed | 0.02 |")
    assert line.replace("\\|", "").count("|") == 11  # ten cells
    assert figures_table([row]).splitlines()[2].startswith("| a\\|b | 1 |")
