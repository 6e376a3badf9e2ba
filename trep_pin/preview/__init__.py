"""Before a run: ``trep-pin preview RECIPE``, what the recipe's path asks of the arm.

:func:`preview` rolls the recipe's resolver out kinematically along its path
(no dynamics, zero deflection) and measures joint positions, speeds and
torques against their limits and the closeness of both singularities;
:func:`write_preview` writes ``preview.json``, ``preview.png`` and a Rerun
recording of the arm following the path.
"""

from .measures import NEAR_KINEMATIC, Preview, PreviewWarning, preview, preview_warnings

__all__ = ["NEAR_KINEMATIC", "Preview", "PreviewWarning", "preview", "preview_warnings"]
