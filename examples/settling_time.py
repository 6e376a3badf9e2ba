r"""A metric of one's own, outside the trep-pin package: the base's settling time.

The settling time is the time from which the base deflection
:math:`\|\Delta\xi\|` stays within a band about the equilibrium to the end of
the run: 0 when it never left the band, ``nan`` when it had not settled by
the end.

Register it under a name and every summary of this process has it::

    from trep_pin import register_metric
    register_metric("settling_time")(settling_time)

or name it in a recipe by file path (relative to the recipe)::

    metrics: [../examples/settling_time.py:settling_time]

Run this file to see it on TREP-R: the paper's pseudoinverse (Exp. 1) against
its vibration suppression (Exp. 3).
"""

from __future__ import annotations

import numpy as np

#: The band [m or rad] the deflection must stay within.
BAND = 0.1e-3


def settling_time(tr, band: float = BAND) -> float:
    r"""The time [s] from which :math:`\|\Delta\xi\| \le` ``band`` to the end of the run.

    Args:
        tr: A :class:`~trep_pin.trajectory.Trajectory`.
        band: The band [m or rad].
    """
    outside = np.flatnonzero(np.linalg.norm(tr.dxi, axis=1) > band)
    if outside.size == 0:
        return 0.0
    if outside[-1] == tr.t.shape[0] - 1:
        return float("nan")  # still outside at the end: not settled
    return float(tr.t[outside[-1] + 1])


def main() -> None:
    from pathlib import Path

    from trep_pin import build_experiment, load_recipe, simulate, summarize

    root = Path(__file__).resolve().parents[1]
    for name in ("trep_r_pinv", "trep_r_pinv_sc"):
        exp = build_experiment(load_recipe(root / "recipes" / f"{name}.yaml"))
        s = summarize(simulate(exp), [settling_time])
        t = s.extra["settling_time"]
        when = "not settled" if t != t else f"settled at {t:.2f} s"
        print(
            f"{name}: |dxi| within {BAND * 1e3:.1f} mm: {when} (path ends at {exp.path.duration:.1f} s)"
        )


if __name__ == "__main__":
    main()
