"""Exceptions of trep-pin.

Every error raised on purpose by trep-pin derives from :class:`TrepPinError`,
so that a caller can catch them all at once; the subclasses tell the family.
Messages say what was found and what was expected, and an error carries its
context as fields, never to be parsed back out of the message: ``field`` is
the input it is about, as a recipe key relative to its section where there
is one (``masses``, ``task.frame``, ``gains.K``), ``source`` the file.
"""

from __future__ import annotations


class TrepPinError(Exception):
    """Base class of all trep-pin errors.

    Attributes:
        field: The input the error is about (a recipe key relative to the
            section the raising code reads, e.g. ``task.frame`` for
            :class:`~trep_pin.robot.Robot`), or None.
    """

    def __init__(self, message: str = "", *, field: str | None = None):
        self.field = field
        super().__init__(message)


class ModelError(TrepPinError):
    """A URDF that cannot be loaded, or a joint or frame that does not exist.

    ``field`` is relative to the recipe's ``robot`` section (``urdf``,
    ``masses``, ``locked_joints``, ``task.frame``, ``base.joints``, ...).
    """


class MountError(ModelError):
    """A compliant mount (``robot.mount``) that cannot be built.

    Attributes:
        key: The key of the mount section (``axes``, ``stiffness``,
            ``pose.xyz``, ...), or ``urdf`` for the arm's file.
    """

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(message, field=f"mount.{key}" if key != "urdf" else key)


class JointLimitError(ModelError):
    """Position limits set on a joint that the model cannot take.

    Attributes:
        source: The URDF.
        joint: The joint named.
        detail: What is wrong with it.
    """

    def __init__(self, source: str, joint: str, message: str):
        self.source = source
        self.joint = joint
        self.detail = message
        super().__init__(
            f"{source}: joint_limits: {joint}: {message}", field=f"joint_limits.{joint}"
        )


class LimitError(TrepPinError):
    """A joint-limit guard or joint limits with values that cannot be used.

    Attributes:
        key: The parameter (``horizon``, ``velocity_scale``, ``lower``, ...).
    """

    def __init__(self, key: str, message: str):
        self.key = key
        super().__init__(f"joint limits: {key}: {message}", field=key)


class RecipeError(TrepPinError):
    """A recipe that is malformed: unknown key, wrong type, missing file.

    Attributes:
        source: The recipe file (or ``<string>``).
        key: The dotted recipe key.
    """

    def __init__(self, source: str, key: str, message: str):
        self.source = source
        self.key = key
        super().__init__(f"{source}: {key}: {message}", field=key)


class ResolverError(TrepPinError):
    """An unknown resolver, bad resolver parameters or a resolver that fails.

    ``field`` is ``name`` (the resolver itself, the default) or ``params``
    (its parameters), relative to the recipe's ``resolver`` section.
    """

    def __init__(self, message: str = "", *, field: str | None = "name"):
        super().__init__(message, field=field)


class DimensionError(TrepPinError):
    """Matrices or vectors whose dimensions do not fit together."""


class SimulationError(TrepPinError):
    """A simulation that cannot start (for example an unreachable start)."""


def add_note(exc: BaseException, note: str) -> None:
    """``exc.add_note(note)`` where Python has it (3.11 and later); nothing on 3.10, where
    calling it raised an ``AttributeError`` in place of ``exc``."""
    if hasattr(exc, "add_note"):
        exc.add_note(note)


def error_record(exc: BaseException | None) -> dict | None:
    """What ``summary.json`` keeps of the error of its code that stopped a run (``error``):
    its type, message and traceback; None for a run no such error stopped."""
    if exc is None:
        return None
    import traceback

    return {
        "type": type(exc).__name__,
        "message": str(exc),
        "traceback": "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)),
    }


def first_of_failures(errors: list[BaseException], stream=None) -> BaseException:
    """The error a command raises when several of its runs were stopped by an error of
    their code: the first, once the tracebacks of the others are printed to ``stream``
    (default ``sys.stderr``), each one's also in its run's ``summary.json``."""
    import sys
    import traceback

    stream = sys.stderr if stream is None else stream
    for i, exc in enumerate(errors[1:], 2):
        print(f"trep-pin: failed run {i} of {len(errors)}:", file=stream)
        traceback.print_exception(type(exc), exc, exc.__traceback__, file=stream)
    first = errors[0]
    if len(errors) > 1:
        add_note(
            first,
            f"trep-pin: {len(errors)} runs failed; this is the first, the others' tracebacks "
            "are above, each one's in its run's summary.json (error.traceback)",
        )
    return first
