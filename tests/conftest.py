"""Shared fixtures: the TREP-R model from the local URDF and the paper's start.

The suite writes nothing outside the repository and the temporary folder: the
composed URDFs of mounted arms (``TREP_PIN_CACHE``) and the per-user folders
of the libraries it drives (``XDG_CACHE_HOME``, ``XDG_CONFIG_HOME``,
``XDG_DATA_HOME``: matplotlib's font cache, Rerun's analytics) go to one
temporary folder for the session, set before any test runs so that the
command-line runs and sweep workers the tests start inherit it.

Tests that need the optional extra ``robots`` (example-robot-data) skip where
it is not installed; the session's summary lists them by name, and with
``TREP_PIN_REQUIRE_ROBOTS=1`` (as in ``.ci/run``) they fail instead.
"""

from __future__ import annotations

import atexit
import functools
import os
import shutil
import signal
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

# Ctrl-C is tested for real: a suite started with SIGINT ignored (``cmd &`` in a shell
# without job control, ``nohup``) would pass that on to every command it runs, and
# trep-pin keeps an ignored signal ignored.  Take it back here.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

from trep_pin.robot import Robot
from trep_pin.task import Task

ROOT = Path(__file__).resolve().parents[1]

#: The session's folder for what the libraries would write under the user's home; a
#: process the session starts that imports this file (a sweep or Ray worker unpickling a
#: test's function) finds it in the environment and uses the same folder.
_HOME_VAR = "TREP_PIN_TEST_HOME"
_OWN_HOME = not os.environ.get(_HOME_VAR)
USER_DIRS = Path(os.environ.get(_HOME_VAR) or tempfile.mkdtemp(prefix="trep-pin-tests-"))
os.environ[_HOME_VAR] = str(USER_DIRS)
for _var, _sub in [("TREP_PIN_CACHE", "trep-pin"), ("XDG_CACHE_HOME", "cache"),
                   ("XDG_CONFIG_HOME", "config"), ("XDG_DATA_HOME", "data")]:  # fmt: skip
    os.environ[_var] = str(USER_DIRS / _sub)

#: The reason of a skip for want of the ``robots`` extra (how the summary finds them).
ROBOTS_MISSING = "example-robot-data is not installed (pip install 'trep-pin[robots]')"
#: Set to 1 where the ``robots`` extra must be installed: its tests fail instead of skipping.
REQUIRE_ROBOTS = "TREP_PIN_REQUIRE_ROBOTS"


def _remove_user_dirs() -> None:
    if _OWN_HOME:
        shutil.rmtree(USER_DIRS, ignore_errors=True)


# at the session's end, and again at the process's exit (after the libraries' own exit
# handlers, which may still write there: Rerun's analytics)
atexit.register(_remove_user_dirs)


def pytest_unconfigure(config):
    _remove_user_dirs()


def pytest_terminal_summary(terminalreporter):
    """Name the tests skipped for want of the ``robots`` extra."""
    skipped = [
        r.nodeid
        for r in terminalreporter.stats.get("skipped", [])
        if ROBOTS_MISSING in str(r.longrepr)
    ]
    if skipped:
        terminalreporter.section("tests that need the robots extra (skipped)")
        for nodeid in skipped:
            terminalreporter.line(nodeid)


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
    """A random arm configuration inside the joint limits [rad]; a joint without limits
    (continuous) within one turn, [-pi, pi]."""
    lower = np.where(np.isfinite(robot.q_min), robot.q_min, -np.pi)
    upper = np.where(np.isfinite(robot.q_max), robot.q_max, np.pi)
    return rng.uniform(lower + margin, upper - margin)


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
        if os.environ.get(REQUIRE_ROBOTS) == "1":
            pytest.fail(f"{REQUIRE_ROBOTS}=1 but {ROBOTS_MISSING}")
        pytest.skip(ROBOTS_MISSING)


@functools.cache
def compare_runs(arm: str) -> tuple[tuple[str, object], ...]:
    """The runs of an arm recipe's ``compare`` section, once per session: ((label,
    :class:`~trep_pin.job.RecipeRun`), ...), as ``trep-pin compare`` labels and runs them
    (without the convergence check)."""
    import warnings

    from trep_pin.compare import recipe_resolvers, run_labels, with_resolver
    from trep_pin.compare.comparison import run_each
    from trep_pin.recipe import build_experiment, load_recipe

    recipe = load_recipe(ROOT / "recipes" / f"{arm}_pinv_sc.yaml")
    recipes = [with_resolver(recipe, spec) for spec in recipe_resolvers(recipe)]
    labels = run_labels(recipes)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the partial/redundancy notes are tested elsewhere
        runs = run_each(recipes, [build_experiment(r) for r in recipes], labels,
                        check_convergence=False)  # fmt: skip
    return tuple(zip(labels, runs))
