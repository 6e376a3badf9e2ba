"""What the lockstep tests share: a batch's members against their runs alone."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
from conftest import robot_data_file

from trep_pin import build_experiment, load_recipe, simulate
from trep_pin.batch import simulate_batch
from trep_pin.trajectory import ROW_ARRAYS

ROOT = Path(__file__).resolve().parents[1]
RECIPES = ROOT / "recipes"
TREP_R = RECIPES / "trep_r_pinv_sc.yaml"


def assert_same_run(alone, batched, atol=1e-12):
    """The same rows (to ``atol``), flags, diagnostics (in order) and ending."""
    assert (batched.status, batched.reason, batched.count) == (
        alone.status,
        alone.reason,
        alone.count,
    )
    for name in ROW_ARRAYS:
        a, b = getattr(alone, name), getattr(batched, name)
        if a is None or b is None:  # an optional series (tau_peak): both or neither
            assert a is None and b is None, name
            continue
        if a.dtype == bool:
            assert np.array_equal(a, b), name
        else:
            np.testing.assert_allclose(b, a, rtol=0, atol=atol, equal_nan=True, err_msg=name)
    assert list(batched.diagnostics) == list(alone.diagnostics)
    for key, col in alone.diagnostics.items():
        np.testing.assert_allclose(batched.diagnostics[key], col, rtol=0, atol=atol, err_msg=key)


def in_lockstep(batched) -> bool:
    """Members of one batch share its wall time (runs alone have their own)."""
    return len({tr.wall_time_s for tr in batched}) == 1


def runs_both_ways(recipes, **kwargs):
    alone = [simulate(build_experiment(r)) for r in recipes]
    batched = simulate_batch([build_experiment(r) for r in recipes], **kwargs)
    for a, b in zip(alone, batched):
        assert not isinstance(b, BaseException), b
        assert_same_run(a, b)
    return alone, batched


def arm_recipe(name: str, duration: float):
    """An arm recipe cut to ``duration``; skips where its URDF is example-robot-data's and
    the ``robots`` extra is not installed."""
    text = (RECIPES / f"{name}.yaml").read_text()
    uri = re.search(r"urdf: (package://\S+)", text)
    if uri:
        robot_data_file(uri.group(1))
    return load_recipe(RECIPES / f"{name}.yaml").with_overrides({"simulation.duration": duration})


def trep_r(duration=0.4, **changes):
    return load_recipe(TREP_R).with_overrides({"simulation.duration": duration, **changes})
