"""trep-pin: redundant manipulators on compliant bases, with vibration suppression.

One run flows one way: a :class:`Robot` (URDF, compliant base, :class:`Task`)
and a reference path make an :class:`Experiment` with a :class:`Resolver`
and a :class:`Simulator`; :func:`simulate` runs its control loop into a
:class:`Trajectory`, which :func:`summarize` and :func:`assess` judge.
Recipes (:mod:`trep_pin.recipe`) build all of it from YAML, and
:func:`run_recipe` runs one into a folder of outputs.
"""

from .lazy import exports

#: Where each public name lives: a name is imported from its module when it is first used,
#: so that ``import trep_pin`` (and ``trep-pin --help``) loads only what is asked for
#: (:mod:`trep_pin.lazy`).
_HOMES = {
    "exceptions": (
        "DimensionError",
        "ModelError",
        "RecipeError",
        "ResolverError",
        "SimulationError",
        "TrepPinError",
    ),
    "experiment": ("Experiment", "Limits", "SensorNoise"),
    "job": ("run_recipe",),
    "kinematics": ("Kinematics",),
    "limits": ("GuardedCommand", "JointLimits", "LimitGuard"),
    "metrics": ("Summary", "register_metric", "summarize"),
    "mount": ("Mount", "MountError", "mount"),
    "paths": (
        "Arc",
        "Hold",
        "Line",
        "OrientationHold",
        "Reference",
        "ReferencePath",
        "Slerp",
        "TaskPath",
    ),
    "recipe": ("Recipe", "build_experiment", "load_recipe", "parse_recipe"),
    "resolvers": (
        "Gains",
        "PartialSuppressionWarning",
        "Resolution",
        "Resolver",
        "available_resolvers",
        "make_resolver",
        "register_resolver",
    ),
    "robot": ("Robot",),
    "run": ("simulate",),
    "servo": ("EndStops",),
    "simulation": ("Servo", "Simulator"),
    "task": ("Task",),
    "trajectory": ("Trajectory",),
    "validity": ("RunWarning", "ValidityCriteria", "assess"),
}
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


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("trep-pin")
    except PackageNotFoundError:  # pragma: no cover - run from a source tree not installed
        return "0+unknown"


_lazy_getattr, __dir__ = exports(__name__, _HOMES)


def __getattr__(name: str):
    """A public name, imported from its module on first use (:mod:`trep_pin.lazy`);
    ``__version__``; old names, still importable with a DeprecationWarning (see the
    README, "Renamed")."""
    if name == "__version__":
        globals()[name] = value = _version()
        return value
    if name in _RENAMED:
        import warnings

        warnings.warn(
            f"trep_pin.{name} is now trep_pin.{_RENAMED[name]}", DeprecationWarning, stacklevel=2
        )
        return _lazy_getattr(_RENAMED[name])
    return _lazy_getattr(name)
