"""Summary figures of a recorded trajectory: a typed, frozen :class:`Summary`, and metrics
of one's own.

A **metric** is a function of a :class:`~trep_pin.trajectory.Trajectory`
returning a number.  Register one under a name (:func:`register_metric`), or
name it in a recipe by import path (``metrics: [file.py:function]``); its
value is in the summary (``Summary.extra``, ``summary.json``, compare tables,
sweep figures) after the built-in figures.  ``examples/settling_time.py`` is
one.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from types import MappingProxyType

import numpy as np

from . import loading
from .exceptions import TrepPinError
from .trajectory import Trajectory

__all__ = [
    "LATE_WINDOW",
    "Metric",
    "MetricError",
    "RESERVED_NAMES",
    "Summary",
    "available_metrics",
    "metric_function",
    "name_taken",
    "register_metric",
    "resolve_metrics",
    "rms",
    "sign_changes",
    "summarize",
]

#: A metric: a function of a trajectory that returns a number.
Metric = Callable[[Trajectory], float]

#: The window of ``rms_xi_last_2s``: the last 2 s recorded [s].
LATE_WINDOW = 2.0

_NAN = float("nan")

#: Keys that a run's ``summary.json`` and a sweep's rows give to other things than
#: figures: no metric of one's own may take them (it would overwrite them).
RESERVED_NAMES = frozenset(
    {
        # summary.json (trep_pin.job.run_summary, run_recipe)
        "recipe", "recipe_file", "resolver", "resolved_params", "status", "warnings",
        "validity", "convergence", "completed", "diverged", "interrupted", "failed",
        "reason", "error", "sim_wall_time_s", "deflection_unit", "wall_time_s", "realtime_factor",
        # a sweep's rows (trep_pin.sweep.worker.run_point)
        "id", "parameters", "cpu_time_s", "worker", "finished", "python_warnings",
        # a comparison's rows and comparison.csv (trep_pin.compare)
        "run", "converged",
    }
)  # fmt: skip


def name_taken(name: str) -> str | None:
    """Why a metric of one's own cannot be called ``name`` (None: it can)."""
    if name in Summary.names():
        return f"{name!r} is a built-in figure of the summary"
    if name in RESERVED_NAMES:
        return (
            f"{name!r} is a key of the run's summary (summary.json), of a sweep's rows or of a "
            "comparison's"
        )
    return None


def sign_changes(x: np.ndarray) -> int:
    """Number of sign changes of a series (zeros and nan are skipped)."""
    s = np.sign(x[np.isfinite(x)])
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def rms(x: np.ndarray) -> float:
    """Root mean square of a series (nan when it is empty)."""
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


@dataclass(frozen=True)
class Summary:
    r"""The figures of one run; deflections are norms over the base coordinates.

    ``nan`` where a figure does not exist (no orientation axes, no
    redundancy, no step recorded).

    Attributes:
        t_end: Time of the last row [s].
        steps: Rows recorded.
        max_abs_xi: Largest deflection :math:`\|\Delta\xi\|` [m or rad].
        rms_xi_last_2s: RMS deflection over the last :data:`LATE_WINDOW` (2 s)
            recorded [m or rad].
        max_e_track, rms_e_track: Position tracking error norm [m].
        max_e_rot, rms_e_rot: Orientation error norm [rad].
        min_det_JJt: Smallest :math:`\det(JJ^T)` (kinematic singularity at 0).
        det_Jvs_sign_changes: Sign changes of :math:`\det J_{vs}` (None
            without a square :math:`J_{vs}`, or without a recorded row).
        min_as_measure: Smallest algorithmic-singularity measure (the unit of
            :math:`\det J_{vs}`).
        max_abs_dq_cmd: Largest joint speed commanded to the servos.
        max_abs_dq_res: Largest the resolver asked for, before the joint-limit guard.
        saturated_fraction: Share of steps where the resolver asked some joint
            for more than its URDF velocity limit.
    """

    t_end: float = 0.0
    steps: int = 0
    max_abs_xi: float = _NAN
    rms_xi_last_2s: float = _NAN
    max_e_track: float = _NAN
    rms_e_track: float = _NAN
    max_e_rot: float = _NAN
    rms_e_rot: float = _NAN
    min_det_JJt: float = _NAN
    det_Jvs_sign_changes: int | None = 0
    min_as_measure: float = _NAN
    max_abs_dq_cmd: float = _NAN
    max_abs_dq_res: float = _NAN
    saturated_fraction: float = _NAN
    #: The metrics of one's own, by name (:func:`register_metric`), after the built-ins.
    extra: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "extra", MappingProxyType(dict(self.extra)))

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The built-in figures' names, in order (the first keys of :meth:`as_dict`)."""
        return tuple(f.name for f in fields(cls) if f.name != "extra")

    def as_dict(self) -> dict:
        """The figures by name, for ``summary.json`` and tables: the built-ins, then
        :attr:`extra`."""
        return {**{n: getattr(self, n) for n in self.names()}, **self.extra}


class MetricError(TrepPinError):
    """A metric that cannot be registered or loaded (``field``: ``metrics``)."""

    def __init__(self, message: str = "", *, field: str | None = "metrics"):
        super().__init__(message, field=field)


_METRICS: dict[str, Metric] = {}


def register_metric(name: str):
    """Function decorator that registers a metric under ``name``.

    Example:
        >>> @register_metric("peak_tau")
        ... def peak_tau(tr):
        ...     return float(np.abs(tr.tau).max())
    """

    def deco(function):
        if not callable(function):
            raise MetricError(f"register_metric({name!r}): {function!r} is not callable")
        if not (isinstance(name, str) and name.isidentifier()):
            raise MetricError(f"register_metric: expected a name like my_metric, got {name!r}")
        if why := name_taken(name):
            raise MetricError(f"metric name {why}")
        if name in _METRICS and _METRICS[name] is not function:
            raise MetricError(f"metric name {name!r} is already registered")
        _METRICS[name] = function
        return function

    return deco


def available_metrics() -> list[str]:
    """Names of the registered metrics."""
    return sorted(_METRICS)


def metric_function(spec, base_dir: Path | None = None) -> tuple[str, Metric]:
    """``(name, function)`` of a registered name, an import path (``file.py:function``,
    ``module:function``: this runs its code; the name is the function's) or a function.

    Raises:
        MetricError: An unknown name, a file or module that does not load, or
            something that is not callable.
    """
    if callable(spec):
        return getattr(spec, "__name__", repr(spec)), spec
    if spec in _METRICS:
        return spec, _METRICS[spec]
    if not isinstance(spec, str) or loading.split_spec(spec) is None:
        raise MetricError(
            f"unknown metric {spec!r}; expected one of {available_metrics()} or an import path "
            "'package.module:function' or 'file.py:function'"
        )
    function = loading.load_by_path(spec, base_dir, "metric", MetricError)
    if not callable(function):
        raise MetricError(f"metric {spec!r} is not a function of a trajectory")
    name = loading.split_spec(spec)[1]
    if why := name_taken(name):
        raise MetricError(f"metric {spec!r}: {why}")
    return name, function


def resolve_metrics(metrics: Iterable) -> tuple[tuple[str, Metric], ...]:
    """``(name, function)`` of each metric (a registered name, an import path, a function
    or a ``(name, function)`` pair), checked as a recipe's are: a name that is a string,
    not a figure or key of the summary (:func:`name_taken`), and not twice (two lambdas
    are both ``'<lambda>'``: name them with a pair).

    Raises:
        MetricError: An unknown metric, a pair that is not ``(str, callable)``, a name
            taken or given twice.
    """
    out, seen = [], set()
    for spec in metrics:
        if isinstance(spec, tuple):
            if not (len(spec) == 2 and isinstance(spec[0], str) and callable(spec[1])):
                raise MetricError(f"metric {spec!r}: expected a pair (name, function)")
            name, function = spec
        else:
            name, function = metric_function(spec)
        if not name.strip():
            raise MetricError(f"metric {spec!r}: its name is blank")
        if why := name_taken(name):
            raise MetricError(f"metric name {why}")
        if name in seen:
            raise MetricError(
                f"metric {name!r} given twice (a summary holds one value per name; give "
                "each function its own name with a pair (name, function))"
            )
        seen.add(name)
        out.append((name, function))
    return tuple(out)


def _extra(tr: Trajectory, metrics: Iterable) -> dict[str, float]:
    """The metrics' values; a metric that raises or returns no number gives nan, with a
    warning that names it (the run's other figures are kept)."""
    out = {}
    shown = tr.read_only() if hasattr(tr, "read_only") else tr  # its rows are the run's
    for name, function in resolve_metrics(metrics):
        if tr.count == 0:
            out[name] = _NAN
            continue
        try:
            value = float(function(shown))
        except (Exception, SystemExit, KeyboardInterrupt) as exc:  # noqa: BLE001 - user code
            if isinstance(exc, KeyboardInterrupt) and not _its_own(exc):
                raise  # a stop signal: the command stops
            what = (
                f"raised SystemExit({exc.code!r}); a metric may not end the program"
                if isinstance(exc, SystemExit)
                else f"raised {type(exc).__name__}; a metric may not stop the program"
                if isinstance(exc, KeyboardInterrupt)
                else f"failed: {type(exc).__name__}: {exc}"
            )
            warnings.warn(
                f"metric {name!r} {what}; its value is nan",
                RuntimeWarning,
                stacklevel=3,
            )
            value = _NAN
        out[name] = value
    return out


def _its_own(exc: KeyboardInterrupt) -> bool:
    """A KeyboardInterrupt the metric raised itself: not a stop signal's (:class:`Stop`),
    and while the stop signals are held (:func:`~trep_pin.signals.deferred`: a Ctrl-C
    would have been held, not raised in the metric)."""
    from .signals import Stop, holding

    return holding() and not isinstance(exc, Stop)


def summarize(tr: Trajectory, metrics: Iterable = ()) -> Summary:
    """The :class:`Summary` of a run.

    Args:
        tr: The trajectory.
        metrics: Metrics of one's own to add (``Summary.extra``): registered
            names, import paths, functions, or ``(name, function)`` pairs.

    Raises:
        MetricError: A metric that cannot be resolved, or whose name is taken
            (:func:`resolve_metrics`).
    """
    extra = _extra(tr, metrics)
    if tr.count == 0:  # no row: no figure, not even a count of sign changes
        return Summary(det_Jvs_sign_changes=None, extra=extra)
    defl = np.linalg.norm(tr.dxi, axis=1)
    t = tr.t
    late = defl[t >= t[-1] - LATE_WINDOW + 1e-12]
    e = tr.e_track
    e_rot = tr.e_rot if tr.robot.task.orientation_axes else None
    det_jvs = tr.det_Jvs
    w_as = tr.as_measure[np.isfinite(tr.as_measure)]
    cmd = np.abs(tr.dq_cmd[np.isfinite(tr.dq_cmd).all(axis=1)])
    raw = tr.dq_cmd if getattr(tr, "dq_res", None) is None else tr.dq_res
    res = np.abs(raw[np.isfinite(raw).all(axis=1)])
    vmax = np.where(tr.robot.dq_max > 0, tr.robot.dq_max, np.inf)
    return Summary(
        t_end=float(t[-1]),
        steps=int(tr.count),
        max_abs_xi=float(np.max(defl)),
        rms_xi_last_2s=rms(late),
        max_e_track=float(np.max(e)),
        rms_e_track=rms(e),
        max_e_rot=float(np.max(e_rot)) if e_rot is not None else float("nan"),
        rms_e_rot=rms(e_rot) if e_rot is not None else float("nan"),
        min_det_JJt=float(np.min(tr.det_JJt)),
        det_Jvs_sign_changes=sign_changes(det_jvs) if np.any(np.isfinite(det_jvs)) else None,
        min_as_measure=float(np.min(w_as)) if w_as.size else float("nan"),
        max_abs_dq_cmd=float(cmd.max()) if cmd.size else float("nan"),
        max_abs_dq_res=float(res.max()) if res.size else float("nan"),
        saturated_fraction=float(np.mean((res > vmax).any(axis=1))) if res.size else 0.0,
        extra=extra,
    )
