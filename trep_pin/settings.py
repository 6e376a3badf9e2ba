r"""The checked settings of a run: its divergence thresholds (:class:`Limits`), the
noise on its measured deflection (:class:`SensorNoise`) and its gain matrices
(:func:`gain_matrix`).  Errors carry the recipe key they are about as ``field``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .exceptions import DimensionError, SimulationError

__all__ = ["Limits", "SensorNoise", "gain_matrix", "is_real"]


def is_real(value) -> bool:
    """A real number: an int or float (NumPy's too), not a bool or a string."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(
        value, (bool, np.bool_)
    )


@dataclass(frozen=True)
class Limits:
    """When a run counts as diverged.

    Attributes:
        max_deflection: Largest physical base deflection :math:`|\\xi|`, from
            the spring's unloaded rest (the beam's range) [m or rad].
        max_velocity_factor: Largest joint velocity, as a multiple of the
            URDF velocity limit [-].
    """

    max_deflection: float = 0.05
    max_velocity_factor: float = 3.0

    def __post_init__(self):
        for key in ("max_deflection", "max_velocity_factor"):
            value = getattr(self, key)
            if not (is_real(value) and value > 0):  # inf: no limit
                raise SimulationError(
                    f"limits: expected {key} > 0 (inf: no limit), got {value!r}",
                    field=f"simulation.limits.{key}",
                )


@dataclass(frozen=True)
class SensorNoise:
    r"""Gaussian noise on the measured base deflection.

    Each control step the controller measures
    :math:`\Delta\xi_{meas} = \Delta\xi + w`, :math:`w \sim N(0,
    \sigma^2 I_k)` drawn from ``numpy.random.default_rng(seed)``, so a run
    stays deterministic.  The resolver gets :math:`\Delta\xi_{meas}`, and
    the tip position fed back in eq. (23), which includes the deflection,
    becomes :math:`p + J_{base}\, w` (exact for a prismatic base, first
    order for a revolute one).  The trajectory records the true state.

    Attributes:
        deflection: Standard deviation :math:`\sigma` [m or rad]; 0: no noise.
        seed: Seed of the noise generator.
    """

    deflection: float = 0.0
    seed: int = 0

    def __post_init__(self):
        d = self.deflection
        if not (is_real(d) and d >= 0.0 and math.isfinite(d)):
            raise SimulationError(
                f"sensor noise: expected a standard deviation >= 0 [m or rad], got {d!r}",
                field="simulation.sensor_noise.deflection",
            )
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SimulationError(
                f"sensor noise: expected a seed: an integer >= 0, got {seed!r}",
                field="simulation.sensor_noise.seed",
            )


def gain_matrix(value, n: int, what: str, field: str | None = None, name: str = "") -> np.ndarray:
    r"""A gain of eq. (23) or (7) as an ``n`` x ``n`` matrix: finite, symmetric, positive
    semi-definite.

    ``value`` is a scalar, ``n`` diagonal values or a full matrix.  A gain
    with a negative eigenvalue drives its error up instead of down (``K``),
    or injects negative damping into the base (``g_b``): refused.  ``what``
    says what it is in a message, ``name`` (``"gains K: "``) begins it.

    Raises:
        DimensionError: Another shape.
        SimulationError: Not numbers, not finite, not symmetric, or a negative eigenvalue.
    """
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):
        raw = None  # ragged
    if raw is None or raw.dtype.kind not in "iuf":  # not strings, booleans or objects
        raise SimulationError(f"{name}expected numbers ({what}), got {value!r}", field=field)
    a = np.array(raw, dtype=float)  # its own copy: the caller's array may change
    if a.ndim == 0:
        M = np.eye(n) * float(a)
    elif a.shape == (n,):
        M = np.diag(a)
    elif a.shape == (n, n):
        M = a
    else:
        raise DimensionError(
            f"{name}expected a scalar, {n} diagonal values or a {n}x{n} matrix, "
            f"got shape {a.shape}",
            field=field,
        )
    if not np.isfinite(M).all():
        raise SimulationError(f"{name}expected finite numbers ({what}), got {value!r}", field=field)
    scale = max(1.0, float(np.abs(M).max()))
    if not np.allclose(M, M.T, rtol=0.0, atol=1e-12 * scale):
        raise SimulationError(
            f"{name}expected a symmetric matrix ({what}), got {value!r}", field=field
        )
    eig = np.linalg.eigvalsh(M)
    if eig.min() < -1e-12 * scale:
        raise SimulationError(
            f"{name}expected a positive semi-definite {what} (eigenvalues >= 0), got eigenvalues "
            f"{[float(f'{e:.4g}') for e in eig]}",
            field=field,
        )
    return M
