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
from .paths import ReferencePath, sample_many, sampled
from .reach import reach_bound
from .resolvers.base import Gains, Resolver
from .robot import Robot
from .settings import Limits, SensorNoise, gain_matrix, is_real
from .simulation import Simulator
from .task import POSITION_AXES
from .validity import RunWarning, ValidityCriteria, assess

__all__ = ["Experiment", "Limits", "SensorNoise"]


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
        self._check_parts()
        r = self.robot
        self.q0 = np.array(r.check_arm(self.q0, "initial q", "initial.q_deg"), dtype=float)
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
        self._check_duration()
        self._set_base_start()
        self._check_start()
        for key in ("q0", "K", "G_b", "xi0", "xi_rate0", "xi_offset", "xi_eq"):
            getattr(self, key).flags.writeable = False  # its own copies, checked: not edited

    def _check_parts(self) -> None:
        """Each part of the type it must be, the simulator the robot's own."""
        parts = (
            ("robot", Robot, "robot"),
            ("resolver", Resolver, "resolver.name"),
            ("simulator", Simulator, "simulation"),
            ("limits", Limits, "simulation.limits"),
            ("sensor_noise", SensorNoise, "simulation.sensor_noise"),
            ("validity", ValidityCriteria, "validity"),
        )
        for key, kind, where in parts:
            value = getattr(self, key)
            if not isinstance(value, kind):
                hint = (
                    f" (the class itself: write {value.__name__}())"
                    if isinstance(value, type)
                    else ""
                )
                raise SimulationError(
                    f"{key}: expected a {kind.__name__}, got {value!r}{hint}", field=where
                )
        if self.simulator.robot is not self.robot:
            raise SimulationError(
                f"simulator: built for another Robot object than the experiment's "
                f"({self.robot!r}): the physics would be that one's while the controller uses "
                "this one's; build it as Simulator(robot, ...) with the experiment's robot",
                field="simulation",
            )
        if not isinstance(self.name, str):
            raise SimulationError(f"name: expected a string, got {self.name!r}", field="name")
        tol = self.start_tolerance
        if not (is_real(tol) and 0.0 <= tol < math.inf):
            raise SimulationError(
                f"start_tolerance: expected a distance >= 0 [m], got {tol!r}",
                field="simulation.start_tolerance",
            )
        self.metrics = tuple(self.metrics)

    def _check_duration(self) -> None:
        """A finite duration of a whole number of control periods (one at least)."""
        d, dt = self.duration, self.simulator.control_period
        if not (is_real(d) and 0.0 < d < math.inf):
            raise SimulationError(
                f"duration: expected a finite number > 0 [s], got {d!r}",
                field="simulation.duration",
            )
        periods = d / dt
        if periods < 1.0 - 1e-9:
            raise SimulationError(
                f"duration: {d:g} s is shorter than one control period ({dt:g} s): the run "
                "would have no step",
                field="simulation.duration",
            )
        if abs(periods - round(periods)) > 1e-6 * max(1.0, periods):
            n = math.floor(periods)
            raise SimulationError(
                f"duration: {d:g} s is {periods:.6g} control periods of {dt:g} s, not a whole "
                f"number; expected e.g. {n * dt:.12g} or {(n + 1) * dt:.12g} s",
                field="simulation.duration",
            )

    def _set_base_start(self) -> None:
        """``xi_eq``, ``xi0``, ``xi_offset`` and ``xi_rate0`` as arrays of the base's size."""
        r = self.robot
        if self.xi0 is not None and self.xi_offset is not None:
            raise SimulationError(
                "initial xi: give xi0 (absolute) or xi_offset, not both", field="initial.xi_offset"
            )
        if self.xi_eq is None:
            self.xi_eq = static_equilibrium(r, self.q0).xi
        self.xi_eq = np.array(self.xi_eq, dtype=float).reshape(-1)
        if self.simulator.gravity.base and self.xi_eq.shape[0] == r.k:
            self._check_stable()
        offset = np.zeros(r.k) if self.xi_offset is None else np.array(self.xi_offset, float)
        self.xi_offset = offset.reshape(-1)
        if self.xi0 is None and self.xi_offset.shape[0] == r.k:
            self.xi0 = self.xi_eq + self.xi_offset
        self.xi0 = np.array(self.xi_eq if self.xi0 is None else self.xi0, float).reshape(-1)
        rate = self.xi_rate0
        self.xi_rate0 = np.zeros(r.k) if rate is None else np.array(rate, float).reshape(-1)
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
        pd0, vd0 = (np.asarray(a, dtype=float) for a in sampled(self.path, 0.0, r.m))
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
