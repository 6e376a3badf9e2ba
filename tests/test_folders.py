"""Output folders: names, the lock, atomic replacement, leftovers of a killed writer;
and the signals that are held back while a folder is written."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from trep_pin import folders
from trep_pin.folders import (
    COMPARE_MARKER,
    RUN_MARKER,
    FolderError,
    FolderInUse,
    FolderLock,
    OutputFolder,
    WriteError,
    atomic_file,
    check_target,
    name_problem,
)
from trep_pin.signals import Stop, deferred, exit_status, last_signal, stop_signals


def files(folder: Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in sorted(folder.iterdir())}


def write_run(target: Path, text: str, **kw) -> bool:
    with OutputFolder(target, RUN_MARKER, **kw) as f:
        f.path("summary.json").write_text(text)
        return f.commit()


# ------------------------------------------------------------------ names
@pytest.mark.parametrize(
    "name, expect",
    [
        ("", "is empty"),
        (".", "'.', the folder itself"),
        ("..", "'..', the folder above"),
        ("../../x", "contains '/'"),
        ("a/b", "contains '/'"),
        ("/abs", "absolute path"),
        ("a\\b", "contains '\\', so"),  # not '/': it has none
        (".hidden", "starts with '.'"),
        (" a", "blank"),
        ("a\n", "control character"),
        ("x.incomplete", "ends with '.incomplete'"),
        ("x.replaced", "ends with '.replaced'"),
        ("x" * 201, "longer than 200 bytes"),
    ],
)
def test_unfit_names(name, expect):
    assert expect in name_problem(name)


@pytest.mark.parametrize("name", ["trep_r_pinv", "a.b-c_1", "sweep-x", "ü", "x" * 200])
def test_fit_names(name):
    assert name_problem(name) is None


def test_check_target_refuses_the_current_folder_and_its_parents(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub").mkdir()
    for bad in (".", "", "..", str(tmp_path), "sub/.."):
        with pytest.raises(FolderError, match="not usable as an output folder"):
            check_target(bad)
    assert check_target("sub") == tmp_path / "sub"
    with pytest.raises(FolderError, match="root of the file system"):
        check_target("/")


# ------------------------------------------------------------------- lock
def test_lock_names_its_holder_and_is_released(tmp_path):
    target = tmp_path / "a"
    with FolderLock(target, "trep-pin run") as lock:
        held = json.loads(lock.path.read_text())
        assert held["pid"] == os.getpid() and held["host"] == socket.gethostname()
        with pytest.raises(FolderInUse) as err:
            FolderLock(target, "trep-pin compare").acquire()
        assert err.value.holder.pid == os.getpid()
        msg = str(err.value)
        assert f"is being written by trep-pin run (pid {os.getpid()} on " in msg
        assert f"since {held['since']}" in msg and "choose another folder with --out" in msg
    assert not lock.path.exists()
    with FolderLock(target, "trep-pin run"):  # free again
        pass


def test_lock_of_a_dead_process_is_taken_over(tmp_path):
    target = tmp_path / "a"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)  # fmt: skip
    pid = int(dead.stdout)
    lockfile = tmp_path / ".a.lock"
    lockfile.write_text(json.dumps({"pid": pid, "host": socket.gethostname(),
                                    "since": "2020-01-01T00:00:00+00:00",
                                    "command": "trep-pin run"}))  # fmt: skip
    with pytest.warns(UserWarning, match=rf"took over the lock left by trep-pin run \(pid {pid}"):
        lock = FolderLock(target, "trep-pin run").acquire()
    assert lock.previous.pid == pid
    assert json.loads(lockfile.read_text())["pid"] == os.getpid()
    lock.release()


def test_lock_held_by_another_process(tmp_path):
    target = tmp_path / "a"
    code = (
        "import sys, time\n"
        "from trep_pin.folders import FolderLock\n"
        f"l = FolderLock({str(target)!r}, 'trep-pin sweep').acquire()\n"
        "print('held', flush=True)\n"
        "sys.stdin.readline()\n"
        "l.release()\n"
    )
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
    proc = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, env=env)  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == "held"
        with pytest.raises(FolderInUse, match=rf"trep-pin sweep \(pid {proc.pid} on "):
            write_run(target, "new")
        assert not target.exists() and not (tmp_path / "a.incomplete").exists()
    finally:
        proc.communicate("\n", timeout=30)
    assert write_run(target, "new") is False  # released when it ended


# ------------------------------------------------------- atomic replacement
def test_the_earlier_folder_stays_until_the_new_one_is_complete(tmp_path):
    target = tmp_path / "a"
    assert write_run(target, "old") is False
    with OutputFolder(target, RUN_MARKER) as f:
        f.path("summary.json").write_text("new")
        f.path("extra.csv").write_text("x")
        assert files(target) == {RUN_MARKER: files(target)[RUN_MARKER], "summary.json": "old"}
        assert f.commit() is True
    assert files(target)["summary.json"] == "new" and "extra.csv" in files(target)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]  # no lock, no temporary


def test_an_error_or_ctrl_c_before_commit_keeps_the_earlier_folder(tmp_path):
    target = tmp_path / "a"
    write_run(target, "old")
    for exc in (RuntimeError("boom"), KeyboardInterrupt()):
        with pytest.raises(type(exc)), OutputFolder(target, RUN_MARKER) as f:
            f.path("summary.json").write_text("half")
            raise exc
        assert files(target)["summary.json"] == "old"
        assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


def test_two_renames_where_the_exchange_is_missing(tmp_path, monkeypatch):
    monkeypatch.setattr(folders.output, "exchange", lambda a, b: False)
    target = tmp_path / "a"
    write_run(target, "old")
    assert write_run(target, "new") is True
    assert files(target)["summary.json"] == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


def test_a_writer_killed_between_the_two_renames_is_undone(tmp_path):
    target = tmp_path / "a"
    write_run(target, "old")
    # what a kill between "a -> a.replaced" and "a.incomplete -> a" leaves
    os.rename(target, tmp_path / "a.replaced")
    write_run(tmp_path / "b", "new")
    os.rename(tmp_path / "b", tmp_path / "a.incomplete")
    with pytest.warns(UserWarning) as caught, OutputFolder(target, RUN_MARKER) as f:
        assert f.existed  # the earlier run was put back first
        assert files(target)["summary.json"] == "old"
    said = " ".join(str(w.message) for w in caught)
    assert "a.incomplete, left incomplete by a trep-pin run that was stopped" in said
    assert "put back the earlier run" in said
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a"]


def test_refusals(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(FolderError, match="is not empty and was not written by trep-pin run"):
        write_run(mine, "x")
    other = tmp_path / "cmp"
    with OutputFolder(other, COMPARE_MARKER) as f:
        f.commit()
    with pytest.raises(FolderError, match="is a trep-pin compare folder and was not written by"):
        write_run(other, "x")
    (tmp_path / "file").write_text("")
    with pytest.raises(WriteError, match="file: it exists and is not a folder; nothing was"):
        write_run(tmp_path / "file", "x")
    with pytest.raises(WriteError, match="exists and is not a folder; nothing was written"):
        write_run(tmp_path / "file" / "a", "x")
    (tmp_path / "link").symlink_to(mine)
    with pytest.raises(WriteError, match="link: it is a symbolic link"):
        write_run(tmp_path / "link", "x")
    (tmp_path / "x.incomplete").mkdir()
    (tmp_path / "x.incomplete" / "data").write_text("")
    with pytest.raises(FolderError, match="was not written by trep-pin run; trep-pin uses"):
        write_run(tmp_path / "x", "x")
    assert (mine / "notes.txt").read_text() == "keep"
    assert (tmp_path / "x.incomplete" / "data").exists()


def test_legacy_folder_of_known_files_only(tmp_path):
    old = tmp_path / "report"
    old.mkdir()
    (old / "report.md").write_text("old")
    assert write_run(old, "new", legacy=frozenset({"report.md"})) is True
    assert files(old)["summary.json"] == "new" and "report.md" not in files(old)
    mixed = tmp_path / "mixed"
    mixed.mkdir()
    (mixed / "report.md").write_text("old")
    (mixed / "notes.txt").write_text("mine")
    with pytest.raises(FolderError, match="is not empty and was not written by"):
        write_run(mixed, "new", legacy=frozenset({"report.md"}))
    assert files(mixed) == {"notes.txt": "mine", "report.md": "old"}


def test_write_errors_name_the_file_and_what_is_kept(tmp_path):
    target = tmp_path / "a"
    write_run(target, "old")
    with pytest.raises(WriteError) as err, OutputFolder(target, RUN_MARKER) as f:
        with f.writing("timeseries.csv") as path:
            path.write_text("t,x\n0,1\n0.001,")  # half a row
            raise OSError(28, os.strerror(28))
    assert str(err.value) == (
        f"cannot write {target}/timeseries.csv: No space left on device; "
        f"the earlier run in {target} is kept"
    )
    assert files(target)["summary.json"] == "old" and "timeseries.csv" not in files(target)
    with pytest.raises(WriteError, match=r"b/x.rrd: RuntimeError: Bad luck; nothing was written"):
        with OutputFolder(tmp_path / "b", RUN_MARKER) as f, f.writing("x.rrd", (RuntimeError,)):
            raise RuntimeError("Bad luck")
    assert not (tmp_path / "b").exists()


def test_held_log_is_shown_on_success_and_gives_the_reason_of_a_failure(tmp_path, capfd):
    with OutputFolder(tmp_path / "a", RUN_MARKER) as f:
        with f.writing("x", hold_log=True):
            os.write(2, b"native note\n")
        with pytest.raises(WriteError) as err, f.writing("y", (RuntimeError,), hold_log=True):
            os.write(2, b"ERROR Failed to write: No space left on device (os error 28)\n")
            raise RuntimeError("File-writer thread shut down prematurely")
    assert err.value.reason == "No space left on device"
    assert capfd.readouterr().err == "native note\n"


def test_a_target_that_changed_meanwhile_keeps_the_new_files(tmp_path):
    target = tmp_path / "a"
    with pytest.raises(FolderError) as err, OutputFolder(target, RUN_MARKER) as f:
        f.path("summary.json").write_text("new")
        target.mkdir()
        (target / "mine.txt").write_text("keep")  # someone else's folder, made meanwhile
        f.commit()
    assert f"this run's files are in {tmp_path}/a.incomplete" in str(err.value)
    assert files(target) == {"mine.txt": "keep"}
    assert files(tmp_path / "a.incomplete")["summary.json"] == "new"


def test_held_log_is_let_through_when_something_else_fails(tmp_path, capfd):
    with pytest.raises(ValueError), OutputFolder(tmp_path / "a", RUN_MARKER) as f:
        with f.writing("x", (RuntimeError,), hold_log=True):
            os.write(2, b"what the library said\n")
            raise ValueError("a bug")
    assert capfd.readouterr().err == "what the library said\n"


def test_atomic_file(tmp_path):
    path = tmp_path / "sweep.json"
    path.write_text("old")
    with pytest.raises(WriteError, match="sweep.json: No space left on device; the earlier"):
        with atomic_file(path) as tmp:
            assert tmp.suffix == ".json"  # writers that go by the suffix still work
            tmp.write_text("ne")
            raise OSError(28, os.strerror(28))
    assert path.read_text() == "old" and os.listdir(tmp_path) == ["sweep.json"]
    with atomic_file(path) as tmp:
        tmp.write_text("new")
    assert path.read_text() == "new" and os.listdir(tmp_path) == ["sweep.json"]


# ---------------------------------------------------------------- signals
def test_stop_signals_raise_stop_and_say_which():
    """Each signal raises Stop naming it; the handler before (the default, or one a
    library of the process set: Ray's) is back after."""
    before = signal.getsignal(signal.SIGTERM)
    with stop_signals():
        for sig in (signal.SIGINT, signal.SIGTERM):
            with pytest.raises(Stop) as err:
                signal.raise_signal(sig)
            assert err.value.signum == sig and last_signal() == sig
            assert isinstance(err.value, KeyboardInterrupt)
    assert signal.getsignal(signal.SIGTERM) == before
    assert exit_status(signal.SIGINT) == 130 and exit_status(signal.SIGTERM) == 143


def test_sighup_stops_too_and_an_ignored_signal_stays_ignored():
    old = signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as under nohup
    try:
        with stop_signals():
            signal.raise_signal(signal.SIGHUP)  # nothing happens
            assert signal.getsignal(signal.SIGHUP) == signal.SIG_IGN
            with deferred() as held:
                signal.raise_signal(signal.SIGHUP)
            assert held.pending == []
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
        with stop_signals(), pytest.raises(Stop) as err:
            signal.raise_signal(signal.SIGHUP)
        assert exit_status(err.value.signum) == 129
    finally:
        signal.signal(signal.SIGHUP, old)


def test_deferred_holds_signals_until_the_block_ends(capfd):
    done = []
    with stop_signals():
        with pytest.raises(Stop) as err:
            with deferred("the files") as held:
                signal.raise_signal(signal.SIGTERM)
                signal.raise_signal(signal.SIGINT)  # a second one is held too
                done.append("written")
        assert held.pending == [signal.SIGTERM, signal.SIGINT]
        assert err.value.signum == signal.SIGTERM and done == ["written"]
        # the block's own error wins; the held signal is dropped
        with pytest.raises(ValueError), deferred():
            signal.raise_signal(signal.SIGINT)
            raise ValueError
    assert capfd.readouterr().err.splitlines() == [  # one line per block, at its first signal
        "trep-pin: SIGTERM: stopping once the files are complete",
        "trep-pin: SIGINT: stopping once the files are complete",
    ]


def test_deferred_outside_the_main_thread_defers_nothing():
    import threading

    seen = []
    t = threading.Thread(target=lambda: seen.append(deferred().__enter__().pending))
    t.start()
    t.join()
    assert seen == [[]]


def test_warnings_from_the_lock_are_user_warnings(tmp_path):
    (tmp_path / ".a.lock").write_text("garbage")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        FolderLock(tmp_path / "a", "trep-pin run").acquire().release()
    assert "took over the lock left by a process" in str(caught[0].message)
