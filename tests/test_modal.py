"""Free-vibration identification (trep_pin.modal)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import Q0, make_trep_r

from trep_pin.modal import damped_oscillation, free_response


@pytest.mark.parametrize("omega_n,zeta", [(12.66, 0.011), (5.0, 0.05), (30.0, 0.002)])
def test_recovers_a_synthetic_decay(omega_n, zeta):
    t = np.arange(0.0, 6.0, 1e-3)
    wd = omega_n * math.sqrt(1 - zeta**2)
    x = 0.004 * np.exp(-zeta * omega_n * t) * np.cos(wd * t)
    w, z = damped_oscillation(t, x)
    assert w == pytest.approx(wd, rel=1e-4)
    assert z == pytest.approx(zeta, rel=0.01)


def test_trep_r_matches_the_paper():
    t, x = free_response(make_trep_r(), Q0)
    w, z = damped_oscillation(t, x)
    assert w == pytest.approx(12.66, rel=5e-3)  # Sec. 5.1
    assert z == pytest.approx(0.011, rel=0.05)
    assert x[0] == 5e-3 and t[1] - t[0] == pytest.approx(1e-3)


def test_too_short_a_signal_is_refused():
    t = np.linspace(0, 0.1, 100)
    with pytest.raises(ValueError, match="zero crossings"):
        damped_oscillation(t, np.cos(t))
