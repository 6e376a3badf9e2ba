"""What every recording shares: its ids, its timeline, its transform entities, its frame rate.

Everything that varies in time goes column-wise (``send_columns``) on the
timeline :data:`TIMELINE` [s]; the scalar series keep every control step, the
3D animation is thinned to about :data:`ANIMATION_RATE`
(:func:`animation_rows`).
"""

from __future__ import annotations

import contextlib
import uuid

import numpy as np

from ..trajectory import Trajectory

__all__ = [
    "ANIMATION_RATE",
    "APPLICATION_ID",
    "STATIC_TRANSFORMS",
    "TIMELINE",
    "TRANSFORMS",
    "Color",
    "animation_rows",
    "finite_animation_rows",
    "recording_id",
    "rows_at_rate",
]

APPLICATION_ID = "trep_pin"
TIMELINE = "time"
#: Entity of the moving joints' transforms.
TRANSFORMS = "tf"
#: Entity of the joints' static transforms: the URDF's fixed joints, the locked joints.
STATIC_TRANSFORMS = "tf_static"
#: Highest frame rate of the 3D animation [Hz]; the scalar series keep every step.
ANIMATION_RATE = 100.0
#: Namespace of the recording ids (uuid5 of the run name).
_NAMESPACE = uuid.UUID("5b0e0c1e-7f4a-4d55-9b43-1f5d2f0b8a61")

#: An RGB colour, 0-255 per channel.
Color = tuple[int, int, int]


@contextlib.contextmanager
def rrd_file(rec, path, blueprint):
    """Log into ``rec`` in the block; on leaving it, the recording (``blueprint`` its
    default layout) is written to ``path`` by Python's own file I/O.

    A full disk, a read-only folder or a path that is not a file is then an
    ``OSError`` naming the file; Rerun's own file sink (``save``) can wait for ever
    when a write fails.  The recording is held in memory until then (the four-arm
    comparison: about 10 MB).
    """
    stream = rec.binary_stream()
    rec.send_blueprint(blueprint, make_active=False, make_default=True)
    try:
        yield rec
        rec.flush()
        data = stream.read(flush=True) or b""
    finally:
        rec.disconnect()
    with open(path, "wb") as fh:
        fh.write(data)


def recording_id(name: str) -> str:
    """Recording id of a run: the same name always gives the same id."""
    return str(uuid.uuid5(_NAMESPACE, name))


def animation_rows(tr: Trajectory) -> np.ndarray:
    """Rows shown in the 3D animation: at most about ANIMATION_RATE per second, and the last."""
    return rows_at_rate(tr, ANIMATION_RATE)


def rows_at_rate(tr: Trajectory, rate: float) -> np.ndarray:
    """Every how-many-th row gives at most about ``rate`` [Hz] rows per second; with the last."""
    count = tr.t.shape[0]
    if count < 2:
        return np.arange(count)
    dt = float(tr.t[1] - tr.t[0])
    stride = max(1, int(round(1.0 / (rate * dt)))) if dt > 0 else 1
    rows = np.arange(0, count, stride)
    if rows[-1] != count - 1:
        rows = np.append(rows, count - 1)
    return rows


def finite_animation_rows(tr: Trajectory) -> np.ndarray:
    """The :func:`animation_rows` where the state (base and arm) is finite: those drawn."""
    rows = animation_rows(tr)
    return rows[np.isfinite(tr.xi[rows]).all(axis=1) & np.isfinite(tr.q[rows]).all(axis=1)]
