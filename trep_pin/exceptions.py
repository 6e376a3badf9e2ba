"""Exceptions of trep-pin.

Every error raised on purpose by trep-pin derives from :class:`TrepPinError`,
so that a caller can catch them all at once; the subclasses tell the family.
Messages say what was found and what was expected.
"""


class TrepPinError(Exception):
    """Base class of all trep-pin errors."""


class ModelError(TrepPinError):
    """A URDF that cannot be loaded, or a joint or frame that does not exist."""


class RecipeError(TrepPinError):
    """A recipe that is malformed: unknown key, wrong type, missing file."""

    def __init__(self, source: str, key: str, message: str):
        self.source = source
        self.key = key
        super().__init__(f"{source}: {key}: {message}")


class ResolverError(TrepPinError):
    """An unknown resolver, bad resolver parameters or a resolver that fails."""


class DimensionError(TrepPinError):
    """Matrices or vectors whose dimensions do not fit together."""


class SimulationError(TrepPinError):
    """A simulation that cannot start (for example an unreachable start)."""
