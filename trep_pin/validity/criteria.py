"""The thresholds of a run's warnings and the warning itself."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from ..exceptions import TrepPinError
from ..settings import is_real


@dataclass(frozen=True)
class ValidityCriteria:
    """Thresholds of the warnings (recipe section ``validity``).

    Attributes:
        tracking_error: Position error beyond which the tip has left its
            path [m].
        orientation_error: Orientation error beyond which it has [rad].
        tracking_time: How long the error must stay beyond them [s].
        limit_band: A joint this close to a position limit is at it
            [rad or m].
        saturation_fraction: Share of the steps a joint's command or torque
            may spend at its limit without a warning [-] (0: any step warns;
            the default 1 % lets the one-step torque peak of a start from
            rest pass, not a run that rides its limits).
    """

    tracking_error: float = 0.01
    orientation_error: float = 0.05
    tracking_time: float = 0.1
    limit_band: float = 1e-3
    saturation_fraction: float = 0.01

    def __post_init__(self):
        for key in ("tracking_error", "orientation_error", "tracking_time", "limit_band"):
            value = getattr(self, key)
            if not (is_real(value) and value > 0 and math.isfinite(value)):
                raise TrepPinError(f"validity {key}: expected a finite number > 0, got {value!r}")
        f = self.saturation_fraction
        if not (is_real(f) and 0.0 <= f < 1.0):
            raise TrepPinError(f"validity saturation_fraction: expected 0 <= f < 1, got {f!r}")


@dataclass(frozen=True)
class RunWarning:
    """One reason not to take a run's figures at face value.

    Attributes:
        code: One of :data:`WARNING_CODES`.
        message: One line for people.
        figures: The numbers behind it (JSON-ready: floats, strings, and
            mappings of joint name to float).
    """

    code: str
    message: str
    figures: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """``{"code": ..., "message": ..., **figures}``, as ``summary.json`` holds it."""
        return {"code": self.code, "message": self.message, **self.figures}

    @classmethod
    def from_dict(cls, d: dict) -> RunWarning:
        rest = {k: v for k, v in d.items() if k not in ("code", "message")}
        return cls(d["code"], d.get("message", d["code"]), rest)


def criteria_dict(c: ValidityCriteria) -> dict:
    """The thresholds as ``summary.json`` records them."""
    return asdict(c)


def per_joint(names, values, keep) -> dict:
    """``{joint: value}`` of the joints where ``keep`` holds (JSON-ready floats)."""
    return {j: float(v) for j, v, k in zip(names, values, keep) if k}
