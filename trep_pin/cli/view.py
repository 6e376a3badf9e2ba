"""``trep-pin view PATH [--web]``: open a run's or a comparison's recording in the Rerun viewer."""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

from ..exceptions import TrepPinError

__all__ = ["RECORDINGS", "NoRecordingError", "add_subcommand", "cmd_view", "find_recording",
           "viewer_command"]  # fmt: skip

#: The recordings trep-pin writes into a folder, in the order looked for.
RECORDINGS = ("recording.rrd", "comparison.rrd", "singularities.rrd")


class NoRecordingError(TrepPinError):
    """A path that is no recording and no folder holding one."""

    def __init__(self, path: Path, found: list[Path]):
        self.path, self.found = path, found
        if found:
            listed = ", ".join(str(p) for p in found[:5]) + (", ..." if len(found) > 5 else "")
            hint = f"; the folders below it hold {listed}: give one of them"
        else:
            hint = f"; expected an .rrd file or a folder with one of {', '.join(RECORDINGS)}"
        super().__init__(f"{path}: no recording{hint}")


def find_recording(path: Path) -> Path:
    """The recording a path means: an ``.rrd`` file, or the one in a run or comparison folder.

    Raises:
        NoRecordingError: Nothing to open there (the recordings one level
            below a folder of run folders are named in the message).
    """
    path = Path(path)
    if not path.exists():
        raise TrepPinError(f"{path}: no such file or folder")
    if path.is_file() and path.suffix == ".rrd":
        with path.open("rb") as fh:
            if not fh.read(4).startswith(b"RRF"):  # Rerun's files begin with their magic
                raise TrepPinError(f"{path}: not a Rerun recording (no RRF header)")
        return path
    if path.is_dir():
        for name in RECORDINGS:
            if (path / name).is_file():
                return path / name
        below = sorted(p for name in RECORDINGS for p in path.glob(f"*/{name}"))
        raise NoRecordingError(path, below)
    raise NoRecordingError(path, [])


def viewer_command(recording: Path, web: bool = False) -> list[str]:
    """The command that opens ``recording``: the Rerun viewer of this environment's SDK
    (the version that wrote the file), native or, with ``web``, served to the browser."""
    return [sys.executable, "-m", "rerun", *(["--web-viewer"] if web else []), str(recording)]


def add_subcommand(subparsers) -> None:
    """Add ``view`` to an argparse sub-parsers object (``func=cmd_view``)."""
    v = subparsers.add_parser(
        "view",
        help="open a run's or a comparison's recording in the Rerun viewer",
        description="Open the recording of a run folder (recording.rrd), a comparison "
        "folder (comparison.rrd) or an .rrd file in the Rerun viewer.",
    )
    v.add_argument("path", type=Path, help="run or comparison folder, or an .rrd file")
    v.add_argument(
        "--web", action="store_true", help="serve the web viewer and open it in the browser"
    )
    v.set_defaults(func=cmd_view)


def cmd_view(args: argparse.Namespace) -> int:
    """Open the recording; returns the viewer's exit status."""
    recording = find_recording(args.path)
    if not args.web and _no_display():
        raise TrepPinError(
            "view: no display to open the viewer on (DISPLAY and WAYLAND_DISPLAY are not "
            f"set): use --web to serve it to a browser, or open {recording} where there is one"
        )
    print(f"opening {recording}" + (" in the web viewer" if args.web else ""))
    sys.stdout.flush()
    return subprocess.run(viewer_command(recording, args.web), check=False).returncode


def _no_display() -> bool:
    """On Linux, neither an X nor a Wayland display (a server, an SSH session): the native
    viewer would fail after dumping its window system's log."""
    import os

    env = os.environ
    return sys.platform.startswith("linux") and not (
        env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")
    )
