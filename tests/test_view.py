"""``trep-pin view``: the recording of a folder opened in the viewer of this environment."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from trep_pin.cli import EXIT_BAD_INPUT, main
from trep_pin.cli import view as view_cli
from trep_pin.cli.view import NoRecordingError, find_recording, viewer_command
from trep_pin.exceptions import TrepPinError


def _touch(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"RRF2")
    return path


def test_a_run_folder_a_comparison_folder_and_a_file(tmp_path):
    run = _touch(tmp_path / "runs" / "trep_r_pinv" / "recording.rrd")
    comparison = _touch(tmp_path / "compare" / "comparison.rrd")
    assert find_recording(run.parent) == run
    assert find_recording(comparison.parent) == comparison
    assert find_recording(comparison) == comparison


def test_a_folder_of_run_folders_names_them(tmp_path):
    _touch(tmp_path / "runs" / "a" / "recording.rrd")
    _touch(tmp_path / "runs" / "b" / "recording.rrd")
    with pytest.raises(NoRecordingError, match=r"runs: no recording; the folders below") as err:
        find_recording(tmp_path / "runs")
    assert [p.parent.name for p in err.value.found] == ["a", "b"]
    with pytest.raises(NoRecordingError, match=r"expected an \.rrd file or a folder with one"):
        find_recording(_touch(tmp_path / "notes.txt"))
    with pytest.raises(TrepPinError, match=r"missing: no such file or folder"):
        find_recording(tmp_path / "missing")  # it said 'no recording'
    junk = tmp_path / "junk.rrd"
    junk.write_text("not a recording")
    with pytest.raises(TrepPinError, match=r"junk\.rrd: not a Rerun recording"):
        find_recording(junk)  # the viewer was started on it


def test_the_viewer_is_this_environments_sdk(tmp_path):
    rrd = tmp_path / "recording.rrd"
    assert viewer_command(rrd) == [sys.executable, "-m", "rerun", str(rrd)]
    assert viewer_command(rrd, web=True) == [
        sys.executable,
        "-m",
        "rerun",
        "--web-viewer",
        str(rrd),
    ]


def test_the_command_opens_the_folders_recording(tmp_path, monkeypatch, capsys):
    rrd = _touch(tmp_path / "run" / "recording.rrd")
    calls = []

    def fake_run(command, check):
        calls.append(command)
        return subprocess.CompletedProcess(command, 0)

    monkeypatch.setattr(view_cli.subprocess, "run", fake_run)
    monkeypatch.setenv("DISPLAY", ":0")
    assert main(["view", str(rrd.parent)]) == 0
    assert main(["view", str(rrd.parent), "--web"]) == 0
    assert calls == [viewer_command(rrd), viewer_command(rrd, web=True)]
    out = capsys.readouterr().out
    assert f"opening {rrd}\n" in out and "in the web viewer" in out


def test_nothing_to_open_is_bad_input(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == EXIT_BAD_INPUT
    assert "no recording" in capsys.readouterr().err


def test_without_a_display_the_native_viewer_is_refused_for_the_web_one(
    tmp_path, monkeypatch, capsys
):
    """On a server the native viewer failed after dumping its window system's log, exit 1
    (the status of a resolver's bug): bad input, pointing to --web, which still opens."""
    rrd = _touch(tmp_path / "run" / "recording.rrd")
    calls = []
    monkeypatch.setattr(view_cli.subprocess, "run", lambda c, check: calls.append(c) or
                        subprocess.CompletedProcess(c, 0))  # fmt: skip
    monkeypatch.setattr(view_cli.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["view", str(rrd.parent)]) == EXIT_BAD_INPUT
    assert "no display to open the viewer on" in capsys.readouterr().err and not calls
    assert main(["view", str(rrd.parent), "--web"]) == 0
    assert calls == [viewer_command(rrd, web=True)]
