"""The suite writes nothing outside the repository and the temporary folder."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from conftest import ROOT, USER_DIRS

from trep_pin.composition import cache_dir
from trep_pin.mount import Mount, mount
from trep_pin.task import Task


def test_the_mount_cache_and_the_user_folders_are_in_the_temporary_folder():
    tmp = Path(tempfile.gettempdir()).resolve()
    assert USER_DIRS.resolve().is_relative_to(tmp)
    assert cache_dir().resolve().is_relative_to(USER_DIRS.resolve())
    for var in ("XDG_CACHE_HOME", "XDG_CONFIG_HOME", "XDG_DATA_HOME"):
        assert Path(os.environ[var]).resolve().is_relative_to(USER_DIRS.resolve()), var


def test_a_composed_urdf_is_written_to_the_session_cache():
    base = Mount(axes=("x",), stiffness=100.0, mass=0.5)
    robot = mount(ROOT / "robots" / "planar_4r.urdf", base, Task("tip", ("x", "y")))
    path = Path(robot.source)
    assert path.parent == cache_dir() and path.is_file()
