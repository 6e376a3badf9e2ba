"""Rerun recordings (``.rrd``) of runs.

* :mod:`~trep_pin.recording.single`: :func:`write_recording`, one run
  (``recording.rrd`` of a run folder);
* :mod:`~trep_pin.recording.multi`: :func:`write_comparison_recording`,
  several runs side by side (``comparison.rrd`` of ``trep-pin compare``);
* :mod:`~trep_pin.recording.layers`: what both are made of: recording ids,
  the robot's motion and end-tip paths, time series sent column-wise, axis
  framing.
"""

from .layers import APPLICATION_ID, TIMELINE, TRANSFORMS, recording_id
from .multi import SCENE_FRAME, RecordedRun, write_comparison_recording
from .single import run_status, write_recording

__all__ = [
    "APPLICATION_ID",
    "SCENE_FRAME",
    "TIMELINE",
    "TRANSFORMS",
    "RecordedRun",
    "recording_id",
    "run_status",
    "write_comparison_recording",
    "write_recording",
]
