"""Shared fixtures: the TREP-R model from the local URDF and the paper's start."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from trep_pin.robot import Robot
from trep_pin.task import Task

ROOT = Path(__file__).resolve().parents[1]
TREP_R_URDF = ROOT / "robots" / "trep_r.urdf"

#: TREP-R link lengths l1 = l2 = l3 [m] (Table 1 of the paper).
LINK = 0.1
#: The paper's start configuration q = [139, -53, -60] deg [rad].
Q0 = np.deg2rad([139.0, -53.0, -60.0])


def trep_r_task() -> Task:
    return Task("tip", ("x", "y"))


def make_trep_r(**kwargs) -> Robot:
    """TREP-R from the local URDF; keyword arguments go to ``Robot.from_urdf``."""
    return Robot.from_urdf(TREP_R_URDF, ["base_x"], trep_r_task(), **kwargs)


@pytest.fixture(scope="session")
def root() -> Path:
    """The repository root."""
    return ROOT


@pytest.fixture(scope="session")
def urdf_path() -> Path:
    return TREP_R_URDF


@pytest.fixture
def trep_r() -> Robot:
    """A fresh TREP-R robot (base joint ``base_x``, task ``tip`` along x, y)."""
    return make_trep_r()


@pytest.fixture
def q0() -> np.ndarray:
    """The paper's start configuration [rad]."""
    return Q0.copy()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240611)


def random_arm_q(robot: Robot, rng: np.random.Generator, margin: float = 0.05) -> np.ndarray:
    """A random arm configuration inside the joint limits [rad]."""
    return rng.uniform(robot.q_min + margin, robot.q_max - margin)


def random_xi(robot: Robot, rng: np.random.Generator) -> np.ndarray:
    """A random base configuration inside the base joint limits [m]."""
    return rng.uniform(0.5 * robot.xi_min, 0.5 * robot.xi_max)


def rerun_cli() -> str:
    """The ``rerun`` command of this environment (skips the test where there is none)."""
    sibling = Path(sys.executable).with_name("rerun")
    found = str(sibling) if sibling.exists() else shutil.which("rerun")
    if found is None:
        pytest.skip("the rerun command line tool is not installed")
    return found


#: The Franka Panda of example-robot-data (the optional extra ``robots``).
PANDA_URI = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"


def robot_data_file(uri: str) -> Path:
    """A file of example-robot-data (skips the test where the extra is not installed)."""
    from trep_pin import packages
    from trep_pin.exceptions import ModelError

    try:
        return packages.resolve(uri)
    except ModelError:
        pytest.skip("example-robot-data is not installed (pip install 'trep-pin[robots]')")
