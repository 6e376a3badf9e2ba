"""Summary figures of a recorded trajectory: a typed, frozen :class:`Summary`."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from .trajectory import Trajectory

__all__ = ["LATE_WINDOW", "Summary", "rms", "sign_changes", "summarize"]

#: The window of ``rms_xi_last_2s``: the last 2 s recorded [s].
LATE_WINDOW = 2.0

_NAN = float("nan")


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
            without a square :math:`J_{vs}`).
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

    @classmethod
    def names(cls) -> tuple[str, ...]:
        """The figures' names, in order (the keys of :meth:`as_dict`)."""
        return tuple(f.name for f in fields(cls))

    def as_dict(self) -> dict:
        """The figures by name, for ``summary.json`` and tables."""
        return asdict(self)


def summarize(tr: Trajectory) -> Summary:
    """The :class:`Summary` of a run."""
    if tr.count == 0:
        return Summary()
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
    )
