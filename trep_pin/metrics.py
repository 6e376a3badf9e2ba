"""Summary figures of a recorded trajectory."""

from __future__ import annotations

import numpy as np

from .trajectory import Trajectory


def sign_changes(x: np.ndarray) -> int:
    """Number of sign changes of a series (zeros and nan are skipped)."""
    s = np.sign(x[np.isfinite(x)])
    s = s[s != 0]
    return int(np.count_nonzero(s[1:] != s[:-1]))


def rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def summarize(tr: Trajectory, window: float = 2.0) -> dict:
    """Metrics of a run; deflections are norms over the base coordinates.

    Returns:
        ``t_end`` [s], ``max_abs_xi`` [m or rad], ``rms_xi_last_2s`` (RMS of
        the deflection over the last ``window`` seconds recorded),
        ``max_e_track`` and ``rms_e_track`` [m], ``max_e_rot`` and
        ``rms_e_rot`` (orientation error norm [rad]; nan without orientation
        axes), ``min_det_JJt``,
        ``det_Jvs_sign_changes``, ``min_as_measure`` (smallest
        algorithmic-singularity measure, the unit of ``det J_vs``; ``nan``
        without redundancy), ``max_abs_dq_cmd`` (largest joint speed
        commanded to the servos), ``max_abs_dq_res`` (largest the resolver
        asked for, before the joint-limit guard), ``saturated_fraction``
        (share of steps where the resolver asked some joint for more than
        its URDF velocity limit) and ``steps``.
    """
    if tr.count == 0:
        nan = float("nan")
        return dict(t_end=0.0, steps=0, max_abs_xi=nan, rms_xi_last_2s=nan, max_e_track=nan,
                    rms_e_track=nan, max_e_rot=nan, rms_e_rot=nan, min_det_JJt=nan,
                    det_Jvs_sign_changes=0, min_as_measure=nan, max_abs_dq_cmd=nan,
                    max_abs_dq_res=nan, saturated_fraction=nan)  # fmt: skip
    defl = np.linalg.norm(tr.dxi, axis=1)
    t = tr.t
    late = defl[t >= t[-1] - window + 1e-12]
    e = tr.e_track
    e_rot = tr.e_rot if tr.robot.task.orientation_axes else None
    det_jvs = tr.det_Jvs
    w_as = tr.as_measure[np.isfinite(tr.as_measure)]
    cmd = np.abs(tr.dq_cmd[np.isfinite(tr.dq_cmd).all(axis=1)])
    raw = tr.dq_cmd if getattr(tr, "dq_res", None) is None else tr.dq_res
    res = np.abs(raw[np.isfinite(raw).all(axis=1)])
    vmax = np.where(tr.robot.dq_max > 0, tr.robot.dq_max, np.inf)
    return {
        "t_end": float(t[-1]),
        "steps": int(tr.count),
        "max_abs_xi": float(np.max(defl)),
        "rms_xi_last_2s": rms(late),
        "max_e_track": float(np.max(e)),
        "rms_e_track": rms(e),
        "max_e_rot": float(np.max(e_rot)) if e_rot is not None else float("nan"),
        "rms_e_rot": rms(e_rot) if e_rot is not None else float("nan"),
        "min_det_JJt": float(np.min(tr.det_JJt)),
        "det_Jvs_sign_changes": sign_changes(det_jvs) if np.any(np.isfinite(det_jvs)) else None,
        "min_as_measure": float(np.min(w_as)) if w_as.size else float("nan"),
        "max_abs_dq_cmd": float(cmd.max()) if cmd.size else float("nan"),
        "max_abs_dq_res": float(res.max()) if res.size else float("nan"),
        "saturated_fraction": float(np.mean((res > vmax).any(axis=1))) if res.size else 0.0,
    }
