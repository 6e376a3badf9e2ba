"""Faults while trep-pin writes its folders: signals, kills, two writers, full and
read-only disks, a closed stdout.

After each, the folder holds the complete earlier run, the complete new one, or
the new one's files in a folder named ``<name>.incomplete`` — never a mix.  The
signals come at fixed points, not after sleeps: during the simulation from a
test resolver (:data:`RESOLVER`, at a given control step), during the writes
from :data:`DRIVER`, which wraps one function of trep-pin (``FAULT`` =
``module:attribute:before|after:SIGNAL,...``) and then runs the command line.
"""

from __future__ import annotations

import csv
import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from trep_pin import TrepPinError, job
from trep_pin.cli import main
from trep_pin.compare import FILES as COMPARE_FILES
from trep_pin.compare import MARKER as COMPARE_MARKER
from trep_pin.compare import compare
from trep_pin.folders import SINGULARITIES_MARKER, FolderInUse, FolderLock
from trep_pin.outputs import MARKER, RUN_FILES
from trep_pin.recipe import load_recipe
from trep_pin.report import RECIPES, make_report
from trep_pin.signals import stop_signals

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}

RESOLVER = '''
import os, signal, time
from pathlib import Path
from trep_pin import Resolution, Resolver
from trep_pin.resolvers import pinv_apply

class SignalAt(Resolver):
    """The pseudoinverse; at control step `step` it signals itself (or waits for `go`)."""

    def __init__(self, step=10, signals=(), ready=None, go=None):
        self.step, self.signals, self.ready, self.go = step, list(signals), ready, go
        self.calls = 0

    def solve(self, kin, v_ref, ref):
        self.calls += 1
        if self.calls == self.step:
            if self.ready:  # tell the test we hold the folder, and wait for its go
                Path(self.ready).touch()
                end = time.monotonic() + 60
                while not Path(self.go).exists() and time.monotonic() < end:
                    time.sleep(0.01)
            for name in self.signals:
                os.kill(os.getpid(), getattr(signal, name))
        return Resolution(pinv_apply(kin.J, v_ref))
'''

DRIVER = """
import importlib, os, signal, sys

module, attribute, when, names = os.environ["FAULT"].split(":")
owner = importlib.import_module(module)
*path, name = attribute.split(".")
for part in path:
    owner = getattr(owner, part)
original = getattr(owner, name)

def fire():
    for s in names.split(","):
        os.kill(os.getpid(), getattr(signal, s))

def wrapped(*args, **kwargs):
    if when == "before":
        fire()
    out = original(*args, **kwargs)
    if when == "after":
        fire()
    return out

setattr(owner, name, wrapped)
from trep_pin.cli import main
sys.exit(main(sys.argv[1:]))
"""


def recipe(tmp_path: Path, name: str, duration: float = 0.05, **resolver) -> Path:
    """A short TREP-R recipe; ``resolver`` given: the SignalAt resolver with these params."""
    data = yaml.safe_load((ROOT / "recipes" / "trep_r_pinv.yaml").read_text())
    data["name"] = name
    data["robot"]["urdf"] = str(ROOT / "robots" / "trep_r.urdf")
    data["simulation"]["duration"] = duration
    if resolver:
        (tmp_path / "signalling.py").write_text(RESOLVER)
        data["resolver"] = {"name": "signalling.py:SignalAt", "params": resolver}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def trep_pin(tmp_path: Path, *args, fault: str | None = None, **kw) -> subprocess.CompletedProcess:
    """``trep-pin ARGS`` in a subprocess, through :data:`DRIVER` when ``fault`` is given."""
    if fault is None:
        cmd = [sys.executable, "-m", "trep_pin", *map(str, args)]
        env = ENV
    else:
        (tmp_path / "driver.py").write_text(DRIVER)
        cmd = [sys.executable, str(tmp_path / "driver.py"), *map(str, args)]
        env = {**ENV, "FAULT": fault}
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, **kw)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def assert_complete_run(folder: Path, recipe_path: Path, recording: bool = False) -> dict:
    """Every file of a run, of one run: its recipe, a summary, a CSV up to t_end."""
    expect = {MARKER, *RUN_FILES} - (set() if recording else {"recording.rrd"})
    assert set(os.listdir(folder)) == expect
    assert (folder / "recipe.yaml").read_text() == recipe_path.read_text()
    summary = json.loads((folder / "summary.json").read_text())
    with (folder / "timeseries.csv").open() as fh:
        rows = list(csv.reader(fh))[1:]
    assert len(rows) == summary["steps"] and float(rows[-1][0]) == pytest.approx(summary["t_end"])
    if recording:
        assert (folder / "recording.rrd").stat().st_size > 10_000
    return summary


def assert_alone(parent: Path, *names: str) -> None:
    """``parent`` holds these entries and nothing else (no lock, no temporary folder)."""
    assert sorted(os.listdir(parent)) == sorted(names)


def old_run(tmp_path: Path, name: str = "a", duration: float = 0.03) -> tuple[Path, dict]:
    """A finished earlier run in ``tmp_path/out/<name>`` (in-process), and its bytes."""
    out = tmp_path / "out"
    (tmp_path / "old").mkdir()
    path = recipe(tmp_path / "old", name, duration)
    assert main(["run", str(path), "--out", str(out), "--no-recording"]) == 0
    return out / name, snapshot(out / name)


# ------------------------------------------------------------------ names
@pytest.mark.parametrize(
    "name, expect",
    [
        (".", "'.': it is '.', the folder itself"),
        ("", "'': it is empty"),
        ("../../x", "'../../x': it contains '/'"),
        ("/tmp/abs", "'/tmp/abs': it is an absolute path"),
    ],
)
def test_a_name_that_is_not_a_folder_name_is_refused(tmp_path, capsys, name, expect):
    out = tmp_path / "deep" / "er" / "out"
    out.mkdir(parents=True)
    (out / "mine.txt").write_text("keep")
    path = recipe(tmp_path, "x")
    path.write_text(path.read_text().replace("name: x", f"name: {json.dumps(name)}"))
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: name: {expect}" in err and "expected a folder name" in err
    assert sorted(os.listdir(out)) == ["mine.txt"] and (out / "mine.txt").read_text() == "keep"
    assert sorted(os.listdir(tmp_path / "deep")) == ["er"] and not Path("/tmp/abs").exists()


# ----------------------------------------------------- signals in the loop
@pytest.mark.parametrize("sig, status", [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_during_the_simulation_writes_what_was_recorded(tmp_path, sig, status):
    folder, _ = old_run(tmp_path)
    first = recipe(tmp_path, "a", step=10, signals=[sig])
    second = recipe(tmp_path, "b")
    proc = trep_pin(tmp_path, "run", first, second, "--out", folder.parent, "--no-recording")
    assert proc.returncode == status, proc.stderr
    summary = assert_complete_run(folder, first)
    assert summary["interrupted"] is True and summary["steps"] == 9
    why = "stopped by SIGTERM after t = 0.008 s" if sig == "SIGTERM" else "interrupted by the"
    assert summary["reason"].startswith(why)
    assert f"a: INTERRUPTED - {why}" in proc.stdout and "Traceback" not in proc.stderr
    assert_alone(folder.parent, "a")  # b never started


@pytest.mark.parametrize(
    "fault, status, checked",
    [
        ("trep_pin.run:_Run.record_final_state:before:SIGINT", 130, False),  # the loop just ended
        ("trep_pin.job:run_summary:before:SIGINT", 130, False),  # judging the run
        ("trep_pin.job:run_summary:before:SIGINT,SIGINT", 130, False),  # twice
        ("trep_pin.job:convergence_of:before:SIGTERM", 143, True),  # before the reference run
        ("trep_pin.job:write_run_files:before:SIGINT", 130, False),  # the files not begun
    ],
)
def test_a_signal_between_the_loop_and_the_files_keeps_the_run(tmp_path, fault, status, checked):
    """A stop signal after the run's loop ended, before its files were begun: once raised
    there, it left no folder (the run lost, exit 130); it is held until the folder is
    written, the run kept whole, and no further run starts."""
    folder, _ = old_run(tmp_path)
    first, second = recipe(tmp_path, "a"), recipe(tmp_path, "b")
    extra = ["--check-convergence"] if checked else []
    proc = trep_pin(tmp_path, "run", first, second, "--out", folder.parent, *extra, fault=fault)
    assert proc.returncode == status, proc.stderr
    summary = assert_complete_run(folder, first, recording=True)
    assert summary["status"] == "completed" and summary["steps"] == 51
    if checked:  # the reference run, held back from its start, checked nothing
        assert summary["convergence"]["converged"] is None
        assert summary["convergence"]["status"] == ["completed", "interrupted"]
    assert "Traceback" not in proc.stderr
    assert_alone(folder.parent, "a")  # b never started


FORK_HOOK = """
import os, signal, sys, time
from trep_pin.cli import main

def hook():  # in the parent, right after a fork: where a raised Stop is dropped by Python
    os.kill(os.getpid(), signal.SIGINT)
    time.sleep(0.2)  # the handler would run here

os.register_at_fork(after_in_parent=hook)
sys.exit(main(sys.argv[1:]))
"""


def test_a_signal_as_the_recording_process_forks_stops_the_command(tmp_path):
    """A stop signal that came while trep-pin run forked its recording process ran in
    Python's at-fork hooks, which drop what is raised: the run and every recipe after it
    ran on. The signals are blocked around the fork and delivered after it."""
    first, second = recipe(tmp_path, "a"), recipe(tmp_path, "b")
    (tmp_path / "hooked.py").write_text(FORK_HOOK)
    out = tmp_path / "runs"
    proc = subprocess.run(
        [sys.executable, str(tmp_path / "hooked.py"), "run", str(first), str(second),
         "--out", str(out)],
        env=ENV, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == 130, proc.stdout + proc.stderr
    assert "Exception ignored" not in proc.stderr
    assert not (out / "b").exists()  # no further run started


SWALLOWING = """
import os, signal, time
from trep_pin import Resolution, Resolver
from trep_pin.resolvers import pinv_apply

class Swallowing(Resolver):
    \"\"\"The pseudoinverse; at step 10 a SIGTERM is raised in it and dropped (as Python
    drops what a garbage collector's callback raises).\"\"\"

    def solve(self, kin, v_ref, ref):
        if round(ref.t * 1000) == 10:
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(0.05)
            except KeyboardInterrupt:
                pass
        return Resolution(pinv_apply(kin.J, v_ref))
"""


def test_a_signal_dropped_in_a_run_starts_no_further_run(tmp_path):
    """A stop signal raised where Python dropped it: the run goes on to its end, its files
    written, and no further run starts (the recipes after it once ran to their ends)."""
    (tmp_path / "swallowing.py").write_text(SWALLOWING)
    first = recipe(tmp_path, "a")
    data = yaml.safe_load(first.read_text())
    data["resolver"] = {"name": "swallowing.py:Swallowing"}
    first.write_text(yaml.safe_dump(data))
    second = recipe(tmp_path, "b")
    out = tmp_path / "runs"
    proc = trep_pin(tmp_path, "run", first, second, "--out", out, "--no-recording")
    assert proc.returncode == 143, proc.stdout + proc.stderr
    assert "SIGTERM came where it could not stop the run" in proc.stdout
    assert json.loads((out / "a" / "summary.json").read_text())["status"] == "completed"
    assert not (out / "b").exists()


def test_a_signal_that_python_dropped_still_gives_the_signals_exit_status(
    tmp_path, monkeypatch, capsys
):
    """A stop signal raised where Python drops the exception (a garbage collector's
    callback during a report's figures): the command ran on and once exited 0."""
    import trep_pin.cli.check as check

    def swallowing(args):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(1.0)  # the handler runs here and raises
        except KeyboardInterrupt:
            pass  # as Python's "Exception ignored in ..." does
        return 0

    monkeypatch.setattr(check, "cmd_check", swallowing)
    assert main(["check", str(recipe(tmp_path, "a"))]) == 143
    assert "SIGTERM came where it could not stop the command" in capsys.readouterr().err


def test_a_signal_a_library_swallows_while_the_recipes_are_built_starts_no_run(
    tmp_path, monkeypatch, capsys
):
    """trimesh (imported by yourdfpy while a recipe is built) guards its optional imports
    with ``except BaseException``: a Ctrl-C in them was swallowed and every run of the
    command ran to its end. A signal received while the recipes are built stops the
    command before the first run, wherever it was swallowed."""
    import trep_pin.job as job_module

    build = job_module.build_experiment

    def swallowing(recipe):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except BaseException:  # as trimesh's optional imports do
            pass
        return build(recipe)

    monkeypatch.setattr(job_module, "build_experiment", swallowing)
    out = tmp_path / "runs"
    paths = [str(recipe(tmp_path, name)) for name in ("a", "b")]
    assert main(["run", *paths, "--out", str(out), "--no-recording"]) == 130
    assert "trep-pin: interrupted" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())


def test_an_import_held_delivers_the_signal_its_module_swallowed(tmp_path, monkeypatch):
    """:func:`trep_pin.signals.import_held`: the module is imported whole, the Ctrl-C that
    came during its import (which it swallowed) is raised after it."""
    from trep_pin.signals import Stop, import_held

    (tmp_path / "greedy_module.py").write_text(
        "import os, signal, time\n"
        "try:\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    time.sleep(1.0)\n"
        "except BaseException:\n"
        "    pass\n"
        "LOADED = True\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "greedy_module", raising=False)
    t0 = time.perf_counter()
    with stop_signals(), pytest.raises(Stop):
        import_held("greedy_module")
    assert time.perf_counter() - t0 >= 0.95  # held: not raised in its sleep, which ran whole
    assert sys.modules["greedy_module"].LOADED
    assert import_held("greedy_module") is sys.modules["greedy_module"]


def test_sigkill_during_the_simulation_leaves_the_earlier_run(tmp_path):
    folder, before = old_run(tmp_path)
    path = recipe(tmp_path, "a", step=10, signals=["SIGKILL"])
    proc = trep_pin(tmp_path, "run", path, "--out", folder.parent, "--no-recording")
    assert proc.returncode == -signal.SIGKILL
    assert snapshot(folder) == before
    assert_alone(folder.parent, "a", "a.incomplete", ".a.lock")
    assert sorted(os.listdir(folder.parent / "a.incomplete")) == [MARKER, "recipe.yaml"]
    # the next run takes over the dead process's lock and clears its folder, saying so
    good = recipe(tmp_path, "a")
    proc = trep_pin(tmp_path, "run", good, "--out", folder.parent, "--no-recording")
    assert proc.returncode == 0, proc.stderr
    assert "trep-pin: warning: " in proc.stderr
    assert "took over the lock left by trep-pin run (pid " in proc.stderr
    assert "which is no longer running" in proc.stderr
    assert "a.incomplete, left incomplete by a trep-pin run that was stopped" in proc.stderr
    assert assert_complete_run(folder, good)["completed"] is True
    assert_alone(folder.parent, "a")


# ------------------------------------------------------- signals in the writes
def test_a_second_ctrl_c_during_the_writes_waits_for_the_files(tmp_path):
    folder, _ = old_run(tmp_path)
    path = recipe(tmp_path, "a", step=10, signals=["SIGINT"])
    proc = trep_pin(tmp_path, "run", path, "--out", folder.parent,
                    fault="trep_pin.job:write_csv:after:SIGINT,SIGINT")  # fmt: skip
    assert proc.returncode == 130, proc.stderr
    summary = assert_complete_run(folder, path, recording=True)
    assert summary["interrupted"] is True
    assert "trep-pin: SIGINT: stopping once the files of the run are complete" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert_alone(folder.parent, "a")


def test_sigterm_during_the_writes_completes_the_folder_and_stops(tmp_path):
    folder, _ = old_run(tmp_path)
    first, second = recipe(tmp_path, "a"), recipe(tmp_path, "b")
    proc = trep_pin(tmp_path, "run", first, second, "--out", folder.parent, "--no-recording",
                    fault="trep_pin.job:write_csv:after:SIGTERM")  # fmt: skip
    assert proc.returncode == 143, proc.stderr
    assert assert_complete_run(folder, first)["completed"] is True
    assert "(SIGTERM came while its files were written: they are complete; no further run" in (
        proc.stdout
    )
    assert_alone(folder.parent, "a")


@pytest.mark.parametrize(
    "fault, left",
    [
        ("trep_pin.job:write_csv:after:SIGKILL", [MARKER, "recipe.yaml", "timeseries.csv"]),
        (
            "trep_pin.folders:OutputFolder.commit:before:SIGKILL",
            [MARKER, "recipe.yaml", "summary.json", "timeseries.csv"],
        ),
    ],
)
def test_sigkill_during_the_writes_leaves_the_earlier_run(tmp_path, fault, left):
    folder, before = old_run(tmp_path)
    path = recipe(tmp_path, "a")
    proc = trep_pin(tmp_path, "run", path, "--out", folder.parent, "--no-recording", fault=fault)
    assert proc.returncode == -signal.SIGKILL
    assert snapshot(folder) == before
    assert sorted(os.listdir(folder.parent / "a.incomplete")) == left


# ------------------------------------------------------------ two writers
def test_two_runs_on_one_folder(tmp_path):
    ready, go = tmp_path / "ready", tmp_path / "go"
    first = recipe(tmp_path, "a", step=10, ready=str(ready), go=str(go))
    (tmp_path / "other").mkdir()
    second = recipe(tmp_path / "other", "a")  # same name, another resolver
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "trep_pin", "run", str(first), "--out", str(out), "--no-recording"]
    holder = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 60
        while not ready.exists() and holder.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)  # until the first run holds the folder (it then waits for `go`)
        assert ready.exists(), "the first run did not reach its step 10"
        proc = trep_pin(tmp_path, "run", second, "--out", out, "--no-recording")
    finally:
        go.touch()
        stdout, stderr = holder.communicate(timeout=60)
    assert proc.returncode == 2
    host = socket.gethostname()
    assert (
        f"trep-pin: error: {out}/a: is being written by trep-pin run (pid {holder.pid} on {host}, since "
        in proc.stderr
    )  # noqa: E501
    assert "Traceback" not in proc.stderr
    assert holder.returncode == 0, stderr
    summary = assert_complete_run(out / "a", first)  # the first run's files only
    assert summary["resolver"].startswith("SignalAt")
    assert_alone(out, "a")


def test_a_locked_comparison_or_sweep_folder_is_refused(tmp_path):
    from test_sweep import SMALL, Inline, recipe_file

    from trep_pin.sweep import plan_sweep, run_sweep

    path = recipe(tmp_path, "c", duration=0.02)
    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    for target, write in (
        (tmp_path / "cmp", lambda t: compare([load_recipe(path)], t)),
        (tmp_path / "swp", lambda t: run_sweep(plan, t, Inline(), progress=False)),
    ):
        with FolderLock(target, "trep-pin run"):
            with pytest.raises(FolderInUse, match=rf"by trep-pin run \(pid {os.getpid()} on "):
                write(target)
        assert not target.exists()


# ----------------------------------------------------- full, read-only disks
@pytest.fixture
def small_disk(tmp_path):
    """A 128 KiB tmpfs (root and mount rights needed; skipped otherwise)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    made = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=128k", "tmpfs", str(disk)],
                          capture_output=True)  # fmt: skip
    if made.returncode != 0:
        pytest.skip("cannot mount a tmpfs here; test_write_errors_of_a_patched_writer covers it")
    try:
        yield disk
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def test_a_full_disk_keeps_the_earlier_run(small_disk, tmp_path, capfd):
    path = recipe(tmp_path, "a")
    assert main(["run", str(path), "--out", str(small_disk), "--no-recording"]) == 0
    before = snapshot(small_disk / "a")
    capfd.readouterr()
    assert main(["run", str(path), "--out", str(small_disk)]) == 3  # the recording does not fit
    err = capfd.readouterr().err
    said = [line for line in err.splitlines() if line.startswith("trep-pin")]
    assert said == [
        f"trep-pin: error: cannot write {small_disk}/a/recording.rrd: No space left on device; "
        f"the earlier run in {small_disk}/a is kept"
    ]
    assert "ERROR" not in err and "Traceback" not in err  # Rerun's own log is held back
    assert snapshot(small_disk / "a") == before
    assert_alone(small_disk, "a")


def test_a_read_only_disk_is_one_line(small_disk, tmp_path, capfd):
    path = recipe(tmp_path, "a")
    assert main(["run", str(path), "--out", str(small_disk), "--no-recording"]) == 0
    before = snapshot(small_disk / "a")
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    capfd.readouterr()
    assert main(["run", str(path), "--out", str(small_disk), "--no-recording"]) == 3
    assert capfd.readouterr().err.strip().splitlines()[-1] == (
        f"trep-pin: error: cannot write {small_disk}: Read-only file system; "
        f"the earlier run in {small_disk}/a is kept"
    )
    assert main(["compare", str(path), "--out", str(small_disk / "cmp")]) == 3
    assert "cannot write" in capfd.readouterr().err
    assert snapshot(small_disk / "a") == before


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS])
def test_write_errors_of_a_patched_writer(tmp_path, monkeypatch, capsys, code):
    """Where no tmpfs can be mounted: a writer that fails half-way, as a full disk does."""
    path = recipe(tmp_path, "a")
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-recording"]) == 0
    before = snapshot(out / "a")

    def half(target, tr):
        target.write_text("t,xi_base_x\n0,0.00")  # cut mid-row
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(job, "write_csv", half)
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out), "--no-recording"]) == 3
    err = capsys.readouterr().err
    assert err.strip().splitlines()[-1] == (
        f"trep-pin: error: cannot write {out}/a/timeseries.csv: {os.strerror(code)}; "
        f"the earlier run in {out}/a is kept"
    )
    assert snapshot(out / "a") == before
    assert_alone(out, "a")


# ------------------------------------------------------- singularity maps
SINGULARITY_FILES = {
    SINGULARITIES_MARKER,
    "singularities.png",
    "singularities.csv",
    "path.csv",
    "singularities.json",
    "singularities.rrd",
}


def singularities(path: Path, out: Path) -> int:
    """``trep-pin singularities`` of a recipe on a small grid, in-process."""
    return main(["singularities", str(path), "--resolution", "24", "--out", str(out)])


def test_singularities_on_a_full_disk_write_nothing(small_disk, tmp_path, capfd):
    path = recipe(tmp_path, "a")
    assert singularities(path, small_disk / "s") == 3
    err = capfd.readouterr().err
    said = [line for line in err.splitlines() if line.startswith("trep-pin")]
    assert len(said) == 1 and said[0].startswith(f"trep-pin: error: cannot write {small_disk}/s/")
    assert said[0].endswith(": No space left on device; nothing was written")
    assert "Traceback" not in err and "ERROR" not in err
    assert_alone(small_disk)  # no empty folder, no temporary one, no lock


def test_singularities_on_a_read_only_disk_is_one_line(small_disk, tmp_path, capfd):
    path = recipe(tmp_path, "a")
    subprocess.run(["mount", "-o", "remount,ro", str(small_disk)], check=True)
    assert singularities(path, small_disk / "s") == 3
    assert capfd.readouterr().err.strip().splitlines() == [
        f"trep-pin: error: cannot write {small_disk}: Read-only file system; nothing was written"
    ]


@pytest.mark.parametrize("code", [errno.ENOSPC, errno.EROFS])
def test_singularities_keep_the_earlier_folder_when_a_write_fails(
    tmp_path, monkeypatch, capsys, code
):
    """A writer that fails half-way, as a full disk does: one line, exit 3, the earlier
    maps kept whole."""
    from trep_pin.singularities import outputs

    path, out = recipe(tmp_path, "a"), tmp_path / "out" / "s"
    assert singularities(path, out) == 0
    assert set(os.listdir(out)) == SINGULARITY_FILES
    before = snapshot(out)

    def half(target, *args, **kwargs):
        target.write_text("t,q_joint1\n0,0.1")  # cut mid-row
        raise OSError(code, os.strerror(code))

    monkeypatch.setattr(outputs, "write_path_csv", half)
    capsys.readouterr()
    assert singularities(path, out) == 3
    assert capsys.readouterr().err.strip().splitlines() == [
        f"trep-pin: error: cannot write {out}/path.csv: {os.strerror(code)}; "
        f"the earlier singularities folder in {out} is kept"
    ]
    assert snapshot(out) == before
    assert_alone(out.parent, "s")


def test_singularities_out_is_a_file_or_under_one(tmp_path, capsys):
    path = recipe(tmp_path, "a")
    (tmp_path / "afile").write_text("mine")
    for out, why in (
        ("afile", "it exists and is not a folder"),
        ("afile/x", "it (or a folder above it) exists and is not a folder"),
    ):
        assert singularities(path, tmp_path / out) == 3
        assert capsys.readouterr().err.strip().splitlines() == [
            f"trep-pin: error: cannot write {tmp_path / 'afile'}: {why}; nothing was written"
        ]
    assert (tmp_path / "afile").read_text() == "mine"


def test_singularities_refuse_a_folder_they_did_not_write(tmp_path, capsys):
    """Replaced whole, so a folder of other files is refused (exit 2); one written before
    folders had markers (only the command's files) is replaced."""
    path, out = recipe(tmp_path, "a"), tmp_path / "s"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert singularities(path, out) == 2
    assert "output folder exists, is not empty and was not written by trep-pin singularities" in (
        capsys.readouterr().err
    )
    assert snapshot(out) == {"notes.txt": b"mine"}
    (out / "notes.txt").unlink()
    (out / "singularities.json").write_text("{}")  # an earlier version's folder
    assert singularities(path, out) == 0
    assert f"(replaced the earlier singularities folder in {out})" in capsys.readouterr().out
    assert set(os.listdir(out)) == SINGULARITY_FILES
    assert main(["run", str(path), "--out", str(tmp_path / "r"), "--no-recording"]) == 0
    assert singularities(path, tmp_path / "r" / "a") == 2  # a run's folder is not the maps'
    assert "is a trep-pin run folder" in capsys.readouterr().err


# --------------------------------------------------------- a closed stdout
@pytest.mark.parametrize("stderr", [subprocess.PIPE, subprocess.STDOUT])
def test_a_closed_pipe_is_no_traceback_and_the_runs_go_on(tmp_path, stderr):
    first, second = recipe(tmp_path, "a"), recipe(tmp_path, "b")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "trep_pin", "run", str(first), str(second), "--out", str(out),
           "--no-recording"]  # fmt: skip
    proc = subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=stderr, text=True)
    proc.stdout.close()  # as `| head` does
    err = proc.stderr.read() if proc.stderr else ""
    assert proc.wait(timeout=60) == 0, err
    assert "Traceback" not in err and "BrokenPipe" not in err
    assert_complete_run(out / "a", first)
    assert_complete_run(out / "b", second)


# ------------------------------------------------------------- comparisons
def test_compare_stopped_by_sigterm_keeps_the_runs_so_far(tmp_path):
    path = recipe(tmp_path, "c", step=10, signals=["SIGTERM"])
    out = tmp_path / "cmp"
    resolvers = "pinv,signalling.py:SignalAt:step=10;signals=[SIGTERM]"
    proc = trep_pin(tmp_path, "compare", path, "--resolvers", resolvers, "--out", out, cwd=tmp_path)
    assert proc.returncode == 143, proc.stderr
    assert set(os.listdir(out)) == {COMPARE_MARKER, *COMPARE_FILES}
    with (out / "comparison.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [r["interrupted"] for r in rows] == ["false", "true"]
    assert rows[1]["reason"] == "stopped by SIGTERM after t = 0.008 s"
    assert "INTERRUPTED - stopped by SIGTERM" in proc.stdout


def test_compare_stopped_between_two_runs_keeps_the_first(tmp_path):
    """SIGINT as the first run is judged (its loop ended): once it left no comparison,
    the finished run lost; the comparison of the first run is written, the second not
    started."""
    path = recipe(tmp_path, "c")
    out = tmp_path / "cmp"
    fault = "trep_pin.job:run_summary:before:SIGINT"
    proc = trep_pin(tmp_path, "compare", path, "--resolvers", "pinv,pinv_sc", "--out", out,
                    cwd=tmp_path, fault=fault)  # fmt: skip
    assert proc.returncode == 130, proc.stderr
    assert set(os.listdir(out)) == {COMPARE_MARKER, *COMPARE_FILES}
    with (out / "comparison.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["status"], r["steps"]) for r in rows] == [("completed", "51")]
    assert "Traceback" not in proc.stderr
    # the run it did not start is named (the comparison once said nothing of it)
    assert "not run (stopped before them): pinv_sc" in proc.stdout
    assert (
        "Not run (the comparison was stopped before them): **pinv_sc**"
        in (out / "comparison.md").read_text()
    )


def test_compare_killed_while_writing_keeps_the_earlier_comparison(tmp_path):
    path = recipe(tmp_path, "c", duration=0.02)
    out = tmp_path / "cmp"
    compare([load_recipe(path)], out)
    before = snapshot(out)
    proc = trep_pin(tmp_path, "compare", path, "--out", out,
                    fault="trep_pin.compare.writers:write_csv:after:SIGKILL")  # fmt: skip
    assert proc.returncode == -signal.SIGKILL
    assert snapshot(out) == before
    left = set(os.listdir(tmp_path / "cmp.incomplete"))
    assert "comparison.csv" in left and "comparison.rrd" not in left


# -------------------------------------------------------------------- sweeps
def test_sweep_stopped_by_sigterm_then_resumed_after_sweep_json_was_torn(tmp_path):
    from test_sweep import SMALL, Inline, lines, recipe_file

    from trep_pin.sweep import plan_sweep, run_sweep

    class TermAfter(Inline):
        def submit(self, task):
            if len(self.calls) == 2:
                os.kill(os.getpid(), signal.SIGTERM)
            return super().submit(task)

    plan = plan_sweep(load_recipe(recipe_file(tmp_path, SMALL)))
    out = tmp_path / "swp"
    with stop_signals():
        res = run_sweep(plan, out, TermAfter(), progress=False)
    assert res.interrupted and res.stop_signal == signal.SIGTERM and len(res.rows) == 2
    with (out / "results.csv").open() as fh:
        assert len(list(csv.reader(fh))) == 1 + 2
    meta = (out / "sweep.json").read_text()
    (out / "sweep.json").write_text(meta[: len(meta) // 2])  # as an old version's kill left it
    (out / ".results.incomplete.csv").write_text("id,")  # and a table cut short
    backend = Inline()
    res = run_sweep(plan, out, backend, progress=False)
    assert len(backend.calls) == 2 and res.resumed == 2 and len(res.rows) == 4
    assert res.note == (
        f"{out}/sweep.json was unreadable (cut short by a kill?): rebuilt it from this sweep, "
        "keeping the 2 row(s) of results.jsonl that are points of it; rerun with --restart if "
        "the recipe changed since they ran"
    )
    assert json.loads((out / "sweep.json").read_text())["definition"] == plan.definition
    assert len(lines(out / "results.jsonl")) == 4
    assert not (out / ".results.incomplete.csv").exists()


def test_sweep_stopped_before_its_tables_writes_them(tmp_path):
    """SIGINT once the points are in, before the tables are begun (after the last point
    was collected, say): once it left results.jsonl without results.csv (a rerun made
    them); the tables are written, the exit status 130."""
    from test_sweep import SMALL, Inline, recipe_file

    from trep_pin.sweep import plan_sweep, run_sweep

    path = recipe_file(tmp_path, SMALL)
    out = tmp_path / "swp"
    run_sweep(plan_sweep(load_recipe(path)), out, Inline(), progress=False, figure=False)
    (out / "results.csv").unlink()  # the points finished, their table not yet written
    proc = trep_pin(tmp_path, "sweep", path, "--out", out,
                    fault="trep_pin.sweep.driver:_write_outputs:before:SIGINT")  # fmt: skip
    assert proc.returncode == 130, proc.stderr
    with (out / "results.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 4 and all(r["status"] == "completed" for r in rows)
    assert "stopping once the sweep's tables are complete" in proc.stderr


def test_sweep_killed_while_writing_its_table(tmp_path):
    from test_sweep import SMALL, Inline, recipe_file

    from trep_pin.sweep import plan_sweep, run_sweep

    path = recipe_file(tmp_path, SMALL)
    out = tmp_path / "swp"
    run_sweep(plan_sweep(load_recipe(path)), out, Inline(), progress=False, figure=False)
    before = snapshot(out)
    # every point is finished: the command goes straight to the tables
    proc = trep_pin(tmp_path, "sweep", path, "--out", out,
                    fault="trep_pin.sweep.store:csv.writer:after:SIGKILL")  # fmt: skip
    assert proc.returncode == -signal.SIGKILL
    now = snapshot(out)
    assert {k: v for k, v in now.items() if k in before} == before
    assert set(now) - set(before) == {".results.incomplete.csv"}
    proc = trep_pin(tmp_path, "sweep", path, "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "took over the lock left by trep-pin sweep (pid" in proc.stderr
    assert ".results.incomplete.csv" not in os.listdir(out)


# ------------------------------------------------------------------- report
def test_an_interrupted_report_keeps_the_earlier_one(tmp_path):
    recipes = tmp_path / "recipes"
    recipes.mkdir()
    for role, name in RECIPES.items():  # the report's runs, short; the first is interrupted
        stop = {"step": 5, "signals": ["SIGINT"]} if role == "exp1" else {}
        recipe(recipes, name, duration=0.02, **stop)
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").write_text("the earlier report")  # written before markers existed
    with stop_signals(), pytest.raises(KeyboardInterrupt):
        make_report(out, recipes, progress=lambda text: None)
    assert snapshot(out) == {"report.md": b"the earlier report"}
    assert_alone(tmp_path, "recipes", "report")
    (out / "notes.txt").write_text("mine")
    with pytest.raises(TrepPinError, match="is not empty and was not written by trep-pin report"):
        make_report(out, recipes, progress=lambda text: None)
    assert snapshot(out) == {"notes.txt": b"mine", "report.md": b"the earlier report"}


def test_sweep_command_says_which_signal_stopped_it(tmp_path, monkeypatch, capsys):
    from test_sweep import SMALL, recipe_file

    import trep_pin.sweep.cli as sweep_cli
    from trep_pin.sweep import SweepOutcome

    def stopped(plan, folder, *args):
        return SweepOutcome(rows=[], ran=0, resumed=0, crashed=[], interrupted=True,
                            wall_time_s=1.0, busy_time_s=0.0, cpu_time_s=0.0, backend="none",
                            files=[], stop_signal=signal.SIGTERM)  # fmt: skip

    monkeypatch.setattr(sweep_cli, "run_sweep", stopped)
    path = recipe_file(tmp_path, SMALL)
    assert main(["sweep", str(path), "--out", str(tmp_path / "swp")]) == 143
    assert "trep-pin: stopped by SIGTERM with 4 of 4 points left" in capsys.readouterr().err


@pytest.mark.parametrize("batched", [False, True])
def test_a_run_is_said_stopped_by_what_stopped_it_not_by_an_earlier_signal(batched):
    """A SIGTERM an earlier command received in this process (a test, a notebook) made a
    later run, stopped by a KeyboardInterrupt raised without a signal, 'stopped by SIGTERM'
    (its stop signal and exit status too): the loop keeps what stopped it."""
    from trep_pin import signals
    from trep_pin.batch import simulate_batch
    from trep_pin.recipe import build_experiment, load_recipe
    from trep_pin.run import simulate
    from trep_pin.signals import Stop, interrupted_by

    root = Path(__file__).resolve().parents[1]
    recipe = load_recipe(root / "recipes" / "trep_r_pinv_sc.yaml")
    recipe = recipe.with_overrides({"simulation.duration": 0.2})

    def stopping(exc):
        raised = []

        def progress(i, n):  # once, in the loop (its last call comes after it)
            if i >= 50 and not raised:
                raised.append(i)
                raise exc

        return progress

    signals._received.append(signal.SIGTERM)  # an earlier command's
    try:
        for exc, signum, said in (
            (KeyboardInterrupt(), signal.SIGINT, "interrupted by the user"),
            (Stop(signal.SIGTERM), signal.SIGTERM, "stopped by SIGTERM"),
        ):
            exps = [build_experiment(recipe) for _ in range(4 if batched else 1)]
            if batched:
                (tr, *_) = simulate_batch(exps, progress=stopping(exc))
            else:
                tr = simulate(exps[0], progress=stopping(exc))
            assert tr.interrupted and interrupted_by(tr) == signum
            assert tr.reason.startswith(said), tr.reason
    finally:
        signals._received.clear()
