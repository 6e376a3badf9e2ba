r"""How far the task frame can be from the robot's root: a bound of its reach.

Along the chain from the first joint (its origin, before its motion, is
fixed in the world) to the task frame, the frame is at most the sum of the
joints' offsets (each joint's placement in its parent) and of the prismatic
joints' travels away from that origin, whatever the configuration (the
triangle inequality; rotations keep lengths).  A path point farther than
that, in the task's position axes, is one no configuration reaches:
:class:`~trep_pin.experiment.Experiment` refuses such a path before the run.
The bound is loose (it ignores the joint limits and the links' directions):
a path inside it may still leave the arm's workspace, which the run says
(``tracking_lost``) and ``trep-pin preview`` says before it.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["reach_bound"]


def reach_bound(robot) -> tuple[np.ndarray, float]:
    """The origin of the chain's first joint in the world and the task frame's largest
    distance from it [m] (``inf`` with a prismatic joint of unbounded travel)."""
    model = robot.model
    frame = model.frames[robot.frame_id]
    chain = []
    j = frame.parentJoint
    while j > 0:
        chain.append(j)
        j = model.parents[j]
    chain.reverse()
    radius = float(np.linalg.norm(frame.placement.translation))
    for i in chain[1:]:  # the first joint's own placement puts the origin
        radius += float(np.linalg.norm(model.jointPlacements[i].translation))
    for i in chain:
        if "P" in model.joints[i].shortname():
            q = model.joints[i].idx_q
            travel = max(abs(model.lowerPositionLimit[q]), abs(model.upperPositionLimit[q]))
            radius += travel if math.isfinite(travel) else math.inf
    if not chain:
        return frame.placement.translation.copy(), radius
    return model.jointPlacements[chain[0]].translation.copy(), radius
