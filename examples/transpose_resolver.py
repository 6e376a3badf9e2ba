r"""A user-defined resolver, outside the trep-pin package.

Pseudoinverse tracking plus a *transpose* vibration-suppression term,

.. math:: \dot q = J^+ v_{ref} + \beta\, P H_{bm}^T G_b \Delta\xi,
          \qquad P = I - J^+ J.

Since :math:`H_{bm} P H_{bm}^T \succeq 0`, the damping it injects,
:math:`\beta H_{bm} P H_{bm}^T G_b`, is never negative: no sign flip at
algorithmic singularities, for any number of joints and base coordinates.

Use it from a recipe (path relative to the recipe file)::

    resolver:
      name: ../examples/transpose_resolver.py:TransposeSuppression
      params: {beta: 3.0e4}

or from Python: ``make_resolver(TransposeSuppression, {"beta": 3.0e4})``.
Run this file to see it on TREP-R.
"""

from __future__ import annotations

import numpy as np

from trep_pin import Resolution, Resolver
from trep_pin.resolvers import nullspace_projector, pinv_apply


class TransposeSuppression(Resolver):
    """J⁺ v_ref + beta P H_bmᵀ G_b Δξ.

    Args:
        beta: Gain [1/(kg^2 m^2)]: beta * H_bm P H_bmᵀ is the fraction of
            G_b that is injected.
    """

    def __init__(self, beta: float = 3.0e4):
        if not beta >= 0.0:
            raise ValueError(f"beta must be >= 0, got {beta}")
        self.beta = float(beta)

    def solve(self, kin, v_ref, ref) -> Resolution:
        P = nullspace_projector(kin.J)
        G_b = self.gains.G_b  # given once, at setup
        dq_n = self.beta * (P @ kin.H_bm.T @ (G_b @ kin.dxi))  # kin.dxi: the measured deflection
        injected = self.beta * float(np.trace(kin.H_bm @ P @ kin.H_bm.T))
        return Resolution(pinv_apply(kin.J, v_ref) + dq_n, {"injected_fraction": injected})


def main() -> None:
    from pathlib import Path

    from trep_pin import build_experiment, load_recipe, simulate, summarize

    root = Path(__file__).resolve().parents[1]
    recipe = load_recipe(root / "recipes" / "trep_r_user_resolver.yaml")
    tr = simulate(build_experiment(recipe))
    s = summarize(tr)
    print(
        f"{recipe.name}: completed={tr.completed}, max |dxi| = {s.max_abs_xi * 1e3:.2f} mm, "
        f"late RMS = {s.rms_xi_last_2s * 1e3:.3f} mm, max e = {s.max_e_track * 1e3:.2f} mm"
    )


if __name__ == "__main__":
    main()
