"""The default tolerance of "the path lies in a slice" (:mod:`.crossings`), on its own so
that the command's parser (:mod:`.cli`) reads it without NumPy."""

from __future__ import annotations

import math

__all__ = ["SLICE_TOLERANCE"]

#: Default tolerance of "the path lies in the slice": 1° for revolute held
#: joints [rad], 1 mm for prismatic ones [m].
SLICE_TOLERANCE = {"revolute": math.radians(1.0), "prismatic": 1e-3}
