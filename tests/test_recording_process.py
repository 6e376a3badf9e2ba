"""The recording written by a child forked before the run: the same file, or the parent's own."""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest
import rerun as rr

from trep_pin import job
from trep_pin.recipe import build_experiment, load_recipe
from trep_pin.recording import write_recording
from trep_pin.recording_process import RecordingProcess
from trep_pin.run import simulate

RECIPES = Path(__file__).resolve().parent.parent / "recipes"
pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="forks on Linux")


@pytest.fixture(scope="module")
def recipe():
    return load_recipe(RECIPES / "trep_r_pinv_sc.yaml").with_overrides({"simulation.duration": 0.3})


@pytest.fixture(scope="module")
def ran(recipe):
    exp = build_experiment(recipe)
    worker = RecordingProcess.start(exp)
    return exp, worker, simulate(exp)


def _contents(path: Path) -> list:
    """Every row of every entity (static or on the time line) with its columns, sorted:
    what the file holds, whatever chunks the SDK cut it into, without row ids, the
    recording's start time and the run's wall time."""
    rows = []
    for chunk in rr.chunk.RrdReader(path).store().stream().to_chunks():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if "RowId" not in n and not n.endswith("start_time")]
        columns = [batch.column(n).to_pylist() for n in names]
        for values in zip(*columns, strict=True):
            cells = tuple((n, v) for n, v in zip(names, values, strict=True) if v is not None)
            rows.append(repr((str(chunk.entity_path), chunk.is_static, cells)))
    return sorted(rows)


def _gone(pid: int) -> bool:
    try:
        os.waitpid(pid, os.WNOHANG)
    except ChildProcessError:
        return True
    return False


OPTIONS = {"deflection_scale": None, "warnings": [], "convergence": None}


def test_the_child_writes_the_file_the_parent_would(ran, recipe, tmp_path):
    exp, worker, tr = ran
    assert worker is not None
    assert worker.send(tmp_path / "child.rrd", tr, recipe.text, **OPTIONS)
    assert worker.result() == ""  # written; Rerun printed nothing
    worker.close()
    assert _gone(worker.pid)
    write_recording(tmp_path / "parent.rrd", tr, exp, recipe.text, **OPTIONS)
    child, parent = _contents(tmp_path / "child.rrd"), _contents(tmp_path / "parent.rrd")
    assert len(child) == len(parent) > 1000
    assert child == parent


def test_a_child_that_died_leaves_the_file_to_the_parent(recipe, tmp_path):
    exp = build_experiment(recipe)
    worker = RecordingProcess.start(exp)
    os.kill(worker.pid, signal.SIGKILL)
    tr = simulate(exp)
    assert not worker.send(tmp_path / "child.rrd", tr, recipe.text, **OPTIONS)
    assert worker.result() is None
    worker.close()
    assert _gone(worker.pid)
    assert not (tmp_path / "child.rrd").exists()


def test_a_write_that_fails_in_the_child_is_the_parents_to_do(ran, recipe, tmp_path):
    exp, _, tr = ran
    with RecordingProcess.start(exp) as worker:
        # a factor below 1 is refused by write_recording: the child answers that it did not
        assert worker.send(
            tmp_path / "child.rrd", tr, recipe.text, **{**OPTIONS, "deflection_scale": 0.5}
        )
        assert worker.result() is None
    assert _gone(worker.pid)
    with pytest.raises(ValueError, match="deflection"):  # the parent's own write says why
        write_recording(tmp_path / "parent.rrd", tr, exp, recipe.text, deflection_scale=0.5)


def test_a_child_given_nothing_is_ended_and_reaped(recipe):
    worker = RecordingProcess.start(build_experiment(recipe))
    worker.close()
    assert _gone(worker.pid)
    worker.close()  # twice: nothing more to do


def test_a_run_whose_child_died_still_writes_its_recording(recipe, tmp_path, monkeypatch):
    started, start = [], RecordingProcess.start

    def start_and_kill(exp):
        worker = start(exp)
        os.kill(worker.pid, signal.SIGKILL)
        started.append(worker)
        return worker

    monkeypatch.setattr(RecordingProcess, "start", start_and_kill)
    res = job.run_recipe(recipe, tmp_path / "killed", recording_process=True)
    monkeypatch.undo()
    assert started and _gone(started[0].pid)
    assert res.summary["status"] == "completed"
    s = res.summary
    options = {"warnings": s["warnings"], "convergence": s["convergence"]}
    write_recording(tmp_path / "own.rrd", res.trajectory, res.experiment, recipe.text, **options)
    assert _contents(res.out_dir / "recording.rrd") == _contents(tmp_path / "own.rrd")


def test_no_child_where_no_recording_is_written(recipe, tmp_path, monkeypatch):
    def refuse(exp):
        raise AssertionError("forked for a run without a recording")

    monkeypatch.setattr(RecordingProcess, "start", refuse)
    res = job.run_recipe(recipe, tmp_path, recording=False, recording_process=True)
    assert not (res.out_dir / "recording.rrd").exists()


def test_a_warning_of_the_childs_write_is_issued_in_the_parent(recipe, tmp_path, monkeypatch):
    import warnings

    import trep_pin.recording

    real = trep_pin.recording.write_recording

    def warning(*args, **kwargs):
        warnings.warn("a mesh not converted for the viewer", UserWarning, stacklevel=1)
        return real(*args, **kwargs)

    monkeypatch.setattr(trep_pin.recording, "write_recording", warning)
    exp = build_experiment(recipe)
    with RecordingProcess.start(exp) as worker:  # forked with the write that warns
        tr = simulate(exp)
        assert worker.send(tmp_path / "child.rrd", tr, recipe.text, **OPTIONS)
        with pytest.warns(UserWarning, match="a mesh not converted") as caught:
            assert worker.result() == ""
    assert len(caught) == 1 and caught[0].filename == __file__
    assert (tmp_path / "child.rrd").stat().st_size > 0


def test_a_stopped_child_does_not_hold_a_command_that_was_asked_to_stop(
    ran, recipe, tmp_path, monkeypatch
):
    """The child stopped (SIGSTOP) after it took the job: once a stop signal is held the
    parent waits SIGNAL_GRACE for it, then writes the recording itself (it waited forever;
    only SIGKILL ended the command, the run lost)."""
    import time

    import trep_pin.recording_process as rp
    from trep_pin.signals import deferred

    monkeypatch.setattr(rp, "SIGNAL_GRACE", 0.3)
    exp, _, tr = ran
    worker = RecordingProcess.start(exp)
    with pytest.raises(KeyboardInterrupt):
        with deferred("the files of the test"):
            assert worker.send(tmp_path / "child.rrd", tr, recipe.text, **OPTIONS)
            os.kill(worker.pid, signal.SIGSTOP)
            os.kill(os.getpid(), signal.SIGINT)  # held until the block ends
            t0 = time.monotonic()
            assert worker.result() is None  # not written by the child: the parent's to do
            assert time.monotonic() - t0 < 5.0
            worker.close()
    assert _gone(worker.pid)


def _links(pid: int) -> list[str]:
    out = []
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            out.append(os.readlink(f"/proc/{pid}/fd/{fd}"))
        except OSError:
            pass
    return out


def test_the_child_holds_no_descriptor_of_the_parents_but_its_pipes(recipe, tmp_path):
    """A run folder's lock held by the parent: its inherited copy in the child outlived a
    killed parent and refused the next run as 'being written'. The child closes it at once
    (within 5 s here: before it is ready)."""
    import time

    from trep_pin.folders import FolderLock

    lock = FolderLock(tmp_path / "run", "trep-pin run").acquire()
    try:
        assert any(t.endswith(".run.lock") for t in _links(os.getpid()))
        worker = RecordingProcess.start(build_experiment(recipe))
        end = time.monotonic() + 5.0
        while any(t.endswith(".run.lock") for t in _links(worker.pid)):
            assert time.monotonic() < end, _links(worker.pid)
            time.sleep(0.01)
        worker.close()
        assert _gone(worker.pid)
    finally:
        lock.release()
