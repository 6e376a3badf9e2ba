"""trep-pin: redundant manipulators on compliant bases, with vibration suppression.

One run flows one way: a :class:`Robot` (URDF, compliant base, :class:`Task`)
and a reference path make an :class:`Experiment` with a :class:`Resolver`
and a :class:`Simulator`; :func:`simulate` runs its control loop into a
:class:`Trajectory`, which :func:`summarize` and :func:`assess` judge.
Recipes (:mod:`trep_pin.recipe`) build all of it from YAML, and
:func:`run_recipe` runs one into a folder of outputs.
"""

from importlib.metadata import PackageNotFoundError as _NotInstalled
from importlib.metadata import version as _version

from .exceptions import (
    DimensionError,
    ModelError,
    RecipeError,
    ResolverError,
    SimulationError,
    TrepPinError,
)
from .experiment import Experiment, Limits, SensorNoise
from .job import run_recipe
from .kinematics import Kinematics
from .limits import GuardedCommand, JointLimits, LimitGuard
from .metrics import Summary, register_metric, summarize
from .mount import Mount, MountError, mount
from .paths import (
    Arc,
    Hold,
    Line,
    OrientationHold,
    Reference,
    ReferencePath,
    Slerp,
    TaskPath,
)
from .recipe import Recipe, build_experiment, load_recipe, parse_recipe
from .resolvers import (
    Gains,
    PartialSuppressionWarning,
    Resolution,
    Resolver,
    available_resolvers,
    make_resolver,
    register_resolver,
)
from .robot import Robot
from .run import simulate
from .servo import EndStops
from .simulation import Servo, Simulator
from .task import Task
from .trajectory import Trajectory
from .validity import RunWarning, ValidityCriteria, assess

try:
    __version__ = _version("trep-pin")
except _NotInstalled:  # pragma: no cover - run from a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    # the model
    "Kinematics",
    "Mount",
    "Robot",
    "Task",
    "mount",
    # reference paths
    "Arc",
    "Hold",
    "Line",
    "OrientationHold",
    "Reference",
    "ReferencePath",
    "Slerp",
    "TaskPath",
    # resolvers
    "Gains",
    "PartialSuppressionWarning",
    "Resolution",
    "Resolver",
    "available_resolvers",
    "make_resolver",
    "register_resolver",
    # the joint limits every command passes
    "GuardedCommand",
    "JointLimits",
    "LimitGuard",
    # simulation
    "EndStops",
    "Experiment",
    "Limits",
    "SensorNoise",
    "Servo",
    "Simulator",
    "simulate",
    # results
    "RunWarning",
    "Trajectory",
    "ValidityCriteria",
    "Summary",
    "assess",
    "register_metric",
    "summarize",
    # recipes
    "Recipe",
    "build_experiment",
    "load_recipe",
    "parse_recipe",
    "run_recipe",
    # errors
    "DimensionError",
    "ModelError",
    "MountError",
    "RecipeError",
    "ResolverError",
    "SimulationError",
    "TrepPinError",
]

_RENAMED = {"Path": "ReferencePath"}


def __getattr__(name: str):
    """Old names, still importable with a DeprecationWarning (see the README, "Renamed")."""
    if name in _RENAMED:
        import warnings

        warnings.warn(
            f"trep_pin.{name} is now trep_pin.{_RENAMED[name]}", DeprecationWarning, stacklevel=2
        )
        return globals()[_RENAMED[name]]
    raise AttributeError(f"module 'trep_pin' has no attribute {name!r}")
