r"""What one run is: the :class:`Experiment` (robot, path, resolver, gains, start,
simulator, thresholds), checked when it is made.

The start is the static equilibrium of the base at ``q0`` (:mod:`trep_pin.equilibrium`)
unless ``xi0`` or ``xi_offset`` say otherwise; it must lie on the path within
``start_tolerance`` and within the joint limits.  Errors carry the recipe key
they are about as ``field`` (``gains.K``, ``initial.q_deg``, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .equilibrium import EQUILIBRIUM_MODES, equilibrium_stiffness, static_equilibrium
from .exceptions import DimensionError, SimulationError
from .limits import LimitGuard
from .paths import ReferencePath, sample_many
from .reach import reach_bound
from .resolvers.base import Gains, Resolver
from .robot import Robot
from .simulation import Simulator
from .task import POSITION_AXES
from .validity import RunWarning, ValidityCriteria, assess

__all__ = ["Experiment", "Limits", "SensorNoise"]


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
            if not (isinstance(value, (int, float, np.number)) and value > 0):  # inf: no limit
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
        if not (self.deflection >= 0.0 and math.isfinite(self.deflection)):
            raise SimulationError(
                f"sensor noise: expected a standard deviation >= 0, got {self.deflection}",
                field="simulation.sensor_noise.deflection",
            )
        seed = self.seed
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise SimulationError(
                f"sensor noise: expected a seed: an integer >= 0, got {seed!r}",
                field="simulation.sensor_noise.seed",
            )


@dataclass
class Experiment:
    """Everything one run needs.

    Attributes:
        robot: Robot model, base and task.
        path: Reference path (task coordinates).
        resolver: Redundancy resolver.
        K: Feedback gain of eq. (23) [1/s], (m, m).
        G_b: Vibration suppression gain of eq. (7) [N s/m], (k, k).
        q0: Initial arm configuration [rad].
        duration: Length of the run [s].
        simulator: The physics (control period, sub-steps, servo).
        xi0: Initial base coordinates, absolute (from the spring's unloaded
            rest) [m or rad]; default: the static equilibrium at ``q0`` plus
            ``xi_offset``.
        xi_rate0: Initial base velocity [m/s or rad/s] (default: zero).
        limits: Divergence thresholds.
        name: Name of the run (used for records).
        start_tolerance: Largest gap between the path's start and the tip [m].
        sensor_noise: Noise on the measured deflection (default: none).
        xi_offset: Initial perturbation from the static equilibrium
            [m or rad] (default: none; not with ``xi0``).
        equilibrium: ``"track"`` (the equilibrium ``xi_eq(q)`` follows the arm,
            quasi-static) or ``"start"`` (the equilibrium at ``q0``, kept);
            see :mod:`trep_pin.equilibrium`.
        validity: The thresholds of the run's warnings (:mod:`trep_pin.validity`).
        limit_guard: Keeps every resolver's command within the joint limits
            (:class:`~trep_pin.limits.LimitGuard`; one without limits gets the
            robot's); default: on, with the robot's limits; ``None``: off.
            Its horizon must be at least the control period.
        xi_eq: The static equilibrium at ``q0``
            (:func:`~trep_pin.equilibrium.static_equilibrium`): computed unless
            given (a builder that needed it first, for the path's start).
        metrics: Metrics of one's own that the run's summary adds
            (``(name, function)`` pairs, :func:`trep_pin.metrics.summarize`).
    """

    robot: Robot
    path: ReferencePath
    resolver: Resolver
    K: np.ndarray
    G_b: np.ndarray
    q0: np.ndarray
    duration: float
    simulator: Simulator
    xi0: np.ndarray | None = None
    xi_rate0: np.ndarray | None = None
    limits: Limits = field(default_factory=Limits)
    name: str = "run"
    start_tolerance: float = 1e-3
    sensor_noise: SensorNoise = field(default_factory=SensorNoise)
    xi_offset: np.ndarray | None = None
    equilibrium: str = "track"
    validity: ValidityCriteria = field(default_factory=ValidityCriteria)
    limit_guard: LimitGuard | None = field(default_factory=LimitGuard)
    xi_eq: np.ndarray | None = field(default=None, repr=False)
    metrics: tuple = ()

    def __post_init__(self):
        r = self.robot
        self.q0 = r.check_arm(self.q0, "initial q", "initial.q_deg")
        if not np.isfinite(self.q0).all():
            raise SimulationError(
                f"initial q: expected finite joint positions, got {self.q0.tolist()}",
                field="initial.q_deg",
            )
        self.K = gain_matrix(self.K, r.m, "feedback gain K [1/s]", "gains.K", "gains K: ")
        self.G_b = gain_matrix(
            self.G_b, r.k, "vibration suppression gain g_b [N s/m]", "gains.g_b", "gains g_b: "
        )
        if self.equilibrium not in EQUILIBRIUM_MODES:
            raise SimulationError(
                f"equilibrium: expected one of {list(EQUILIBRIUM_MODES)}, got {self.equilibrium!r}",
                field="simulation.equilibrium",
            )
        if self.limit_guard is not None:
            self.limit_guard = _bound_guard(self.limit_guard, r, self.simulator.control_period)
        if not self.duration > 0.0:
            raise SimulationError(
                f"duration: expected > 0 s, got {self.duration}", field="simulation.duration"
            )
        self._set_base_start()
        self._check_start()

    def _set_base_start(self) -> None:
        """``xi_eq``, ``xi0``, ``xi_offset`` and ``xi_rate0`` as arrays of the base's size."""
        r = self.robot
        if self.xi0 is not None and self.xi_offset is not None:
            raise SimulationError(
                "initial xi: give xi0 (absolute) or xi_offset, not both", field="initial.xi_offset"
            )
        if self.xi_eq is None:
            self.xi_eq = static_equilibrium(r, self.q0).xi
        self.xi_eq = np.asarray(self.xi_eq, dtype=float).reshape(-1)
        if self.simulator.gravity.base and self.xi_eq.shape[0] == r.k:
            self._check_stable()
        offset = np.zeros(r.k) if self.xi_offset is None else np.asarray(self.xi_offset, float)
        self.xi_offset = offset.reshape(-1)
        if self.xi0 is None and self.xi_offset.shape[0] == r.k:
            self.xi0 = self.xi_eq + self.xi_offset
        self.xi0 = np.asarray(self.xi_eq if self.xi0 is None else self.xi0, float).reshape(-1)
        rate = self.xi_rate0
        self.xi_rate0 = np.zeros(r.k) if rate is None else np.asarray(rate, float).reshape(-1)
        for what, a in (
            ("xi", self.xi0),
            ("xi_eq", self.xi_eq),
            ("xi_offset", self.xi_offset),
            ("xi_rate", self.xi_rate0),
        ):
            if a.shape[0] != r.k:
                raise DimensionError(
                    f"initial {what}: expected {r.k} values for base joints "
                    f"{list(r.base_joints)}, got {a.shape[0]}",
                    field=f"initial.{what}",
                )

    def _check_stable(self) -> None:
        """The base's static equilibrium at ``q0`` stable: gravity does not tip it over its
        spring (:func:`~trep_pin.equilibrium.equilibrium_stiffness` positive definite)."""
        r = self.robot
        K = equilibrium_stiffness(r, self.xi_eq, self.q0)
        eig = np.linalg.eigvalsh(K)
        scale = float(np.abs(np.linalg.eigvalsh(0.5 * (r.K_b + r.K_b.T))).max())
        if eig.min() <= 1e-9 * scale:
            raise SimulationError(
                f"unstable start: gravity tips the base over its spring at the initial q: the "
                f"stiffness about the static equilibrium, K_b + dg_b/dxi, has eigenvalues "
                f"{[float(f'{e:.4g}') for e in eig]} (K_b's "
                f"{[float(f'{e:.4g}') for e in np.linalg.eigvalsh(r.K_b)]}); the base would "
                "fall away from it: stiffen the base or start the arm elsewhere",
                field="initial.q_deg",
            )

    def _check_start(self) -> None:
        """The start within the joint limits, on the path (within ``start_tolerance``)."""
        r = self.robot
        bad = [
            f"{j} = {r.show_value(j, v, 2)} not in [{r.show_value(j, lo, 2)}, "
            f"{r.show_value(j, hi, 2)}]"
            for j, v, lo, hi in zip(r.arm_joints, self.q0, r.q_min, r.q_max)
            if not lo <= v <= hi
        ]
        if bad:
            raise SimulationError(
                "unreachable start: initial q outside joint limits: " + "; ".join(bad),
                field="initial.q_deg",
            )
        self._check_base_start()
        p0 = r.tip_position(self.xi0, self.q0)
        sample = self.path.sample(0.0)
        if not (isinstance(sample, (tuple, list)) and len(sample) == 2):  # not p alone
            raise DimensionError(
                f"path: {type(self.path).__name__}.sample(0.0) returned {sample!r}; expected "
                f"a pair (p_d, v_d), {r.m} values each",
                field="path",
            )
        pd0, vd0 = (np.asarray(a, dtype=float) for a in sample)
        if pd0.ndim != 1 or pd0.shape != vd0.shape or pd0.shape[0] != r.m:
            raise DimensionError(
                f"path: has {pd0.shape[0] if pd0.ndim == 1 else pd0.shape} coordinates (its "
                f"velocity {vd0.shape}), the task has {r.m} ({list(r.task.axes)})",
                field="path",
            )
        if not (np.isfinite(pd0).all() and np.isfinite(vd0).all()):
            raise SimulationError(
                f"path: its start is not finite: p_d = {pd0.tolist()}, v_d = {vd0.tolist()}",
                field="path",
            )
        gap = float(np.linalg.norm(pd0 - p0))
        if gap > self.start_tolerance:
            raise SimulationError(
                f"unreachable start: the path starts at {pd0.round(4).tolist()} m but the end "
                f"tip starts at {p0.round(4).tolist()} m ({gap * 1e3:.1f} mm apart, tolerance "
                f"{self.start_tolerance * 1e3:.1f} mm); move the path or the initial q",
                field="path",
            )
        self._check_reach()

    def _check_reach(self) -> None:
        """Every point of the path (400 along it) within :func:`~trep_pin.reach.reach_bound`
        in the task's position axes; a path whose code raises is left to the run."""
        r = self.robot
        axes = [a for a in r.task.axes if a in POSITION_AXES]
        if not axes:
            return
        origin, radius = reach_bound(r)
        t = np.linspace(0.0, self.duration, 400)
        try:
            pd = sample_many(self.path, t)[0][:, r.task.position_index]
        except Exception:  # noqa: BLE001 - the path's own error, at its step in the run
            return
        rows = [POSITION_AXES.index(a) for a in axes]
        far = np.linalg.norm(pd - origin[rows], axis=1)
        worst = int(np.argmax(far))
        if far[worst] > radius * (1.0 + 1e-9) + 1e-9:
            raise SimulationError(
                f"unreachable path: at t = {t[worst]:.3g} s it is at "
                f"{np.round(pd[worst], 4).tolist()} m, {far[worst]:.4g} m from the first "
                f"joint of the chain to {r.task.frame!r}, beyond the {radius:.4g} m its links "
                "and travels can reach",
                field="path",
            )

    def _check_base_start(self) -> None:
        """The base's start within its joint's range and the divergence threshold: a start
        past either would stop the run at its first step."""
        r, xi, limit = self.robot, self.xi0, self.limits.max_deflection
        for j, v, lo, hi in zip(r.base_joints, xi, r.xi_min, r.xi_max):
            if not (lo <= v <= hi and abs(v) <= limit):
                raise SimulationError(
                    f"unreachable start: base joint {j} starts at {v:.4g}, outside its range "
                    f"[{max(lo, -limit):.4g}, {min(hi, limit):.4g}] (the joint's limits and "
                    "simulation.limits.max_deflection): the run would diverge at its first step",
                    field="initial.xi",
                )

    @property
    def steps(self) -> int:
        """Control steps of the run."""
        return int(round(self.duration / self.simulator.control_period))

    def warnings_of(self, tr) -> list[RunWarning]:
        """The warnings of a run of this experiment (:func:`~trep_pin.validity.assess`): by
        its thresholds, a command on its guard's bounds or its resolver's own saturated."""
        return assess(tr, self.validity, self.limit_guard, self.resolver)

    @property
    def gains(self) -> Gains:
        """What a resolver is given once: ``K`` and ``G_b`` (:meth:`Resolver.setup`), as
        read-only views (a resolver that changed them would change the experiment's)."""
        return Gains(self.K, self.G_b).read_only()


def _bound_guard(guard: LimitGuard, robot: Robot, dt: float) -> LimitGuard:
    """The guard with the robot's limits (unless it has its own), checked against the robot."""
    if not isinstance(guard, LimitGuard):
        raise SimulationError(
            f"limit_guard: expected a LimitGuard or None, got {guard!r}",
            field="resolver.joint_limits",
        )
    if guard.limits is None:
        guard = guard.for_robot(robot)
    if guard.limits.n != robot.n:
        raise DimensionError(
            f"limit_guard: limits for {guard.limits.n} joints, the arm has {robot.n}",
            field="resolver.joint_limits",
        )
    if guard.horizon < dt:
        raise SimulationError(
            f"limit_guard: horizon {guard.horizon} s is shorter than the control period {dt} s; "
            "the position bounds keep a joint within its range only for horizon >= period",
            field="resolver.joint_limits.horizon",
        )
    return guard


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
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise SimulationError(
            f"{name}expected numbers ({what}), got {value!r}", field=field
        ) from None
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
