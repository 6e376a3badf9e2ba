"""Rerun recordings (``.rrd``) of runs.

* :mod:`~trep_pin.recording.single`: :func:`write_recording`, one run
  (``recording.rrd`` of a run folder), with its plots
  (:mod:`~trep_pin.recording.run_plots`) and text
  (:mod:`~trep_pin.recording.documents`);
* :mod:`~trep_pin.recording.multi`: :func:`write_comparison_recording`,
  several runs side by side (``comparison.rrd`` of ``trep-pin compare``);

and what both are made of: :mod:`~trep_pin.recording.stream` (ids, the
timeline, the animation rows), :mod:`~trep_pin.recording.geometry` (the
robot from its URDF), :mod:`~trep_pin.recording.tip` (the end tip and the
planned path), :mod:`~trep_pin.recording.motion` (the robot and tip moving),
:mod:`~trep_pin.recording.framing` (workspace, camera, deflection factor),
:mod:`~trep_pin.recording.series` (time series sent column-wise).
"""

from .multi import SCENE_FRAME, RecordedRun, write_comparison_recording
from .single import run_status, write_recording
from .stream import APPLICATION_ID, TIMELINE, TRANSFORMS, recording_id, rrd_file

__all__ = [
    "APPLICATION_ID",
    "SCENE_FRAME",
    "TIMELINE",
    "TRANSFORMS",
    "RecordedRun",
    "recording_id",
    "rrd_file",
    "run_status",
    "write_comparison_recording",
    "write_recording",
]
