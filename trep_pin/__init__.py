"""trep-pin: redundant manipulators on compliant bases, with vibration suppression.

The core API: a :class:`Robot` (URDF + compliant base + task), reference
paths, pluggable :class:`Resolver` s and the :class:`LimitGuard` every
command passes, the :class:`Simulator` (servo, end stops) and the control
loop :func:`simulate`, whose :class:`Trajectory` :func:`assess` judges
(status and warnings); recipes load all of it from YAML.
"""

from .exceptions import (
    DimensionError,
    ModelError,
    RecipeError,
    ResolverError,
    SimulationError,
    TrepPinError,
)
from .limits import GuardedCommand, JointLimits, LimitGuard
from .mount import Mount, MountError, mount
from .paths import Arc, Hold, Line, Path
from .recipe import Recipe, build_experiment, load_recipe, parse_recipe
from .resolvers import (
    Resolution,
    Resolver,
    available_resolvers,
    make_resolver,
    register_resolver,
)
from .robot import Kinematics, Robot, Task
from .run import Experiment, Limits, Trajectory, simulate
from .servo import EndStops
from .simulation import Servo, Simulator
from .validity import RunWarning, ValidityCriteria, assess

__version__ = "0.1.0"

__all__ = [
    "Arc",
    "DimensionError",
    "EndStops",
    "Experiment",
    "GuardedCommand",
    "Hold",
    "JointLimits",
    "Kinematics",
    "LimitGuard",
    "Limits",
    "Line",
    "ModelError",
    "Mount",
    "MountError",
    "Path",
    "Recipe",
    "RecipeError",
    "RunWarning",
    "Resolution",
    "Resolver",
    "ResolverError",
    "Robot",
    "Servo",
    "SimulationError",
    "Simulator",
    "Task",
    "TrepPinError",
    "Trajectory",
    "ValidityCriteria",
    "assess",
    "available_resolvers",
    "build_experiment",
    "load_recipe",
    "make_resolver",
    "mount",
    "parse_recipe",
    "register_resolver",
    "simulate",
]
