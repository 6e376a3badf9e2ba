r"""The resolver interface: what a redundancy resolver is given and what it returns.

A resolver turns the reference end-tip velocity :math:`v_{ref}` (eq. 23 of
``docs/method.md``) and the measured base deflection :math:`\Delta\xi` into a
joint velocity command :math:`\dot q`.  It is given, once per robot, control
period and gains, everything that does not change during a run
(:meth:`Resolver.setup`), and per control step what does
(:meth:`Resolver.solve`: the kinematics at the measured state, the
reference velocity and the reference itself, with its time).  Between runs
it is :meth:`Resolver.reset`.

The constructor's arguments are recorded as they were given
(:meth:`Resolver.params`), whatever the resolver stores them as.
"""

from __future__ import annotations

import functools
import inspect
import math
import warnings
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .. import linalg
from ..exceptions import ResolverError
from ..kinematics import Kinematics
from ..paths import Reference
from ..robot import Robot

__all__ = [
    "Gains",
    "PartialSuppressionWarning",
    "Resolution",
    "Resolver",
    "check_redundancy",
]


@dataclass(frozen=True)
class Resolution:
    """What a resolver returns.

    Attributes:
        dq: Joint velocity command [rad/s or m/s], shape (n,).
        diagnostics: Named scalars worth recording (written to
            ``timeseries.csv`` as ``diag_<name>``). Keep the same keys at
            every step.
    """

    dq: np.ndarray
    diagnostics: dict[str, float] = field(default_factory=dict)


class Gains(NamedTuple):
    r"""The controller's gains, constant during a run.

    Attributes:
        K: Feedback gain of eq. (23) [1/s], (m, m).
        G_b: Vibration-suppression gain [N s/m], (k, k); the target of
            eq. (7) is :math:`H_{bm}\dot q = G_b\Delta\xi`.
    """

    K: np.ndarray
    G_b: np.ndarray

    def read_only(self) -> Gains:
        """The gains as read-only float views (what a resolver is given: one that changed
        them in place would change the run's controller)."""
        return Gains(*(linalg.read_only_view(g, float) for g in self))


class Resolver(ABC):
    r"""Redundancy resolver: ``(kinematics, v_ref, reference) -> joint velocities``.

    Subclasses take their parameters as keyword arguments of ``__init__``
    (a recipe passes them by name) and implement :meth:`solve`.  Before a
    run the control loop calls :meth:`begin`, which calls :meth:`setup`
    (when the robot, the control period or the gains differ from the last
    setup) and then :meth:`reset`.  After :meth:`setup` the resolver has
    ``self.robot``, ``self.control_period`` and ``self.gains``.

    Example:
        >>> class Transpose(Resolver):
        ...     def __init__(self, alpha: float = 1.0):
        ...         self.alpha = alpha
        ...     def solve(self, kin, v_ref, ref):
        ...         return Resolution(self.alpha * kin.J.T @ v_ref)
    """

    #: Registry name, set by :func:`~trep_pin.resolvers.register_resolver`.
    name: str = ""
    #: The robot, control period [s] and gains of the last :meth:`setup`.
    robot: Robot | None = None
    control_period: float = math.nan
    gains: Gains | None = None

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        if "__init__" in cls.__dict__:
            cls.__init__ = _recording_init(cls.__dict__["__init__"])
        for name in ("__repr__", "resolved"):  # of one's own: a failure must not lose the run
            if name in cls.__dict__ and not getattr(cls.__dict__[name], "_kept", False):
                setattr(cls, name, _kept(cls.__dict__[name]))
        _adapt_legacy(cls)

    def setup(self, robot: Robot, control_period: float, gains: Gains) -> None:
        """Check dimensions and cache what does not change; raise ResolverError if unfit.

        Subclasses that override it call ``super().setup(robot,
        control_period, gains)`` first.

        Args:
            robot: The robot that will be controlled.
            control_period: Control period [s].
            gains: The gains ``K`` and ``G_b`` of the run.
        """
        self.robot, self.control_period, self.gains = robot, float(control_period), gains

    def reset(self) -> None:  # noqa: B027 - a hook: nothing to reset by default
        """Forget what the last run left (warm starts, filters, counters)."""

    def command_bounds(self, robot: Robot):
        """The bounds this resolver keeps its command within, tighter than the run's guard
        may be (a :class:`~trep_pin.limits.LimitGuard` bound to ``robot``), or None: a
        command on them is saturated too (``command_saturated``)."""
        return None

    def begin(self, robot: Robot, control_period: float, gains: Gains) -> None:
        """Get ready for a run: :meth:`setup` unless already set up for these, then :meth:`reset`.

        The resolver is given the gains as read-only views, whoever passes them (a resolver
        that changed them in place would change the run's controller)."""
        gains = Gains(*gains).read_only()
        if not self._set_up_for(robot, control_period, gains):
            self.__dict__.pop("_set_up", None)  # a setup() that raises is not one done
            self.setup(robot, control_period, gains)
            self.robot, self.control_period, self.gains = robot, float(control_period), gains
            self._set_up = True
        self.reset()

    def _set_up_for(self, robot: Robot, control_period: float, gains: Gains) -> bool:
        """A :meth:`setup` by :meth:`begin` returned for these (not only began: a subclass's
        ``super().setup()`` stores them before its own checks)."""
        g = self.gains
        return (
            self.__dict__.get("_set_up", False)
            and self.robot is robot
            and self.control_period == float(control_period)
            and g is not None
            and np.array_equal(g.K, gains.K)
            and np.array_equal(g.G_b, gains.G_b)
        )

    @abstractmethod
    def solve(self, kin: Kinematics, v_ref: np.ndarray, ref: Reference) -> Resolution:
        r"""Joint velocity command for one control step.

        Args:
            kin: Kinematic quantities at the measured state; ``kin.dxi`` is
                the measured base deflection :math:`\Delta\xi` [m or rad],
                from the static equilibrium.
            v_ref: Reference end-tip velocity, eq. (23) [m/s], shape (m,).
            ref: The reference at this step: time ``t`` [s], ``p_d``,
                ``v_d`` and ``R_d`` (:class:`~trep_pin.paths.Reference`).
        """

    def params(self) -> dict:
        """The constructor's parameters as given (defaults included), for records."""
        return dict(self.__dict__.get("_init_params", {}))

    def resolved(self) -> dict:
        """The values the last run used for parameters given relative to the arm's scales
        (:mod:`trep_pin.resolvers.scales`), e.g. ``{"lam": 1.4e-05}``; empty when none is
        relative, or before the run's first step."""
        return {}

    def __repr__(self) -> str:
        try:  # a params() of one's own that fails must not lose the run it names in records
            args = ", ".join(f"{k}={v!r}" for k, v in self.params().items())
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - user code
            args = f"<params() failed: {type(exc).__name__}: {exc}>"
        return f"{type(self).__name__}({args})"


def subclass_params(resolver: Resolver, cls: type) -> dict:
    """The recorded constructor arguments of ``resolver`` that ``cls.__init__`` does not take:
    those of a subclass of ``cls`` whose :meth:`Resolver.params` ``cls`` rewrites (a
    ``PinvSC`` of one's own with a ``ramp`` of its own keeps it in its records)."""
    taken = inspect.signature(cls.__init__).parameters
    return {k: v for k, v in Resolver.params(resolver).items() if k not in taken}


def _kept(method):
    """``__repr__`` or ``resolved`` of one's own that, where it raises, says so instead (a
    name, an empty dict and a warning): the run's records are written after the run, which
    was lost whole for it."""

    @functools.wraps(method)
    def wrapper(self):
        try:
            return method(self)
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - user code
            why = f"{method.__name__}() failed: {type(exc).__name__}: {exc}"
            if method.__name__ == "__repr__":
                return f"{type(self).__name__}(<{why}>)"
            warnings.warn(f"{type(self).__name__}: {why}; not recorded", RuntimeWarning, 2)
            return {}

    wrapper._kept = True
    return wrapper


def _recording_init(init):
    """``init`` that first records its bound arguments as the params: the outermost call's as
    given, then those of the base classes' ``__init__`` it calls that it did not name (a
    ``QP`` of one's own that passes ``**kwargs`` on keeps the QP's defaults)."""
    sig = inspect.signature(init)

    @functools.wraps(init)
    def wrapper(self, *args, **kwargs):
        try:
            bound = sig.bind(self, *args, **kwargs)
        except TypeError:
            pass  # init raises the same error below
        else:
            bound.apply_defaults()
            params = {}
            for name, value in list(bound.arguments.items())[1:]:
                kind = sig.parameters[name].kind
                if kind is inspect.Parameter.VAR_KEYWORD:
                    params.update(value)
                elif kind is not inspect.Parameter.VAR_POSITIONAL:
                    params[name] = value
            recorded = self.__dict__.setdefault("_init_params", {})
            for name, value in params.items():
                recorded.setdefault(name, value)
        init(self, *args, **kwargs)

    return wrapper


def _adapt_legacy(cls) -> None:
    """Run a resolver written for the 0.x interface, with a DeprecationWarning.

    That interface was ``setup(robot, control_period)`` and
    ``solve(kin, v_ref, dxi, G_b)``; ``dxi`` is ``kin.dxi`` and ``G_b``
    is ``self.gains.G_b``.
    """
    solve, setup = cls.__dict__.get("solve"), cls.__dict__.get("setup")
    old_solve = solve is not None and _required(solve) == 5
    old_setup = setup is not None and _required(setup) == 3
    if not (old_solve or old_setup):
        return
    old = [s for s, o in (("setup(robot, control_period)", old_setup),
                          ("solve(kin, v_ref, dxi, G_b)", old_solve)) if o]  # fmt: skip
    warnings.warn(
        f"resolver {cls.__qualname__}: {' and '.join(old)} is the old interface, which still "
        "runs; write setup(robot, control_period, gains) and solve(kin, v_ref, ref) (dxi is "
        "kin.dxi, G_b is self.gains.G_b)",
        DeprecationWarning,
        stacklevel=4,  # the class statement (through __init_subclass__ and ABCMeta.__new__)
    )
    if old_solve:

        @functools.wraps(solve)
        def new_solve(self, kin, v_ref, ref):
            return solve(self, kin, v_ref, kin.dxi, self.gains.G_b)

        cls.solve = new_solve
    if old_setup:

        @functools.wraps(setup)
        def new_setup(self, robot, control_period, gains):
            Resolver.setup(self, robot, control_period, gains)
            setup(self, robot, control_period)

        cls.setup = new_setup


def _required(function) -> int:
    """How many arguments ``function`` needs (``self`` included)."""
    return sum(
        p.default is p.empty and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
        for p in inspect.signature(function).parameters.values()
    )


class PartialSuppressionWarning(UserWarning):
    """A setup where vibration suppression can only be partial, or only traded for tracking."""


def check_redundancy(robot: Robot, who: str, required: bool = True) -> None:
    r"""Check that redundancy is left for vibration suppression; for :meth:`Resolver.setup`.

    The null space of :math:`J` has dimension ``n - m``; the suppression
    constraint (7), :math:`H_{bm}\dot q = G_b\Delta\xi`, has ``k`` rows.

    * ``n <= m``: no null space.  Raises :class:`ResolverError` when
      ``required`` (a resolver that suppresses in the null space), else
      warns (a resolver that can still trade tracking for suppression).
    * ``k > n - m``: warns with :class:`PartialSuppressionWarning`: the
      null-space motion can act on only ``n - m`` of the ``k`` base
      directions, and eq. (7) is met in the least-squares sense.

    Args:
        robot: The robot to control.
        who: The resolver's name, for the messages.
        required: Whether the resolver needs a null space.
    """
    n, m, k = robot.n, robot.m, robot.k
    dims = f"n = {n} arm joints, m = {m} task coordinates, k = {k} base coordinates"
    if n <= m:
        msg = f"{who}: the arm has no redundancy left for vibration suppression ({dims})"
        if required:
            raise ResolverError(f"{msg}; it needs n > m")
        warnings.warn(
            f"{msg}; the vibration-suppression term can only trade tracking for suppression",
            PartialSuppressionWarning,
            stacklevel=3,
        )
    elif k > n - m:
        warnings.warn(
            f"{who}: vibration suppression can only be partial ({dims}): the n - m = {n - m} "
            f"redundant joint(s) act on at most {n - m} of the {k} base coordinates, and "
            "H_bm dq = G_b dxi is met in the least-squares sense only",
            PartialSuppressionWarning,
            stacklevel=3,
        )
