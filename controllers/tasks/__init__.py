"""The task library shared by all missions: one small class per objective."""

from controllers.tasks.frame_tasks import FramePoseTask, FrameTwistTask, RigidGraspTask
from controllers.tasks.joint_tasks import JointLimitsTask, JointVelocityZeroTask
from controllers.tasks.min_altitude import MinAltitudeTask, StaleDepthHoldTask, altitude_is_fresh
from controllers.tasks.point_tasks import FrameAxisTask, FramePositionTask
from controllers.tasks.vehicle_tasks import (
    AlignmentTask,
    AttitudeTask,
    DescentGate,
    HeadingTask,
    HorizontalAttitudeTask,
    LandingTask,
    VehicleFrozenTask,
    WorkspaceTask,
)

__all__ = [
    "AlignmentTask",
    "AttitudeTask",
    "DescentGate",
    "FrameAxisTask",
    "FramePositionTask",
    "HeadingTask",
    "HorizontalAttitudeTask",
    "LandingTask",
    "VehicleFrozenTask",
    "WorkspaceTask",
    "FramePoseTask",
    "FrameTwistTask",
    "JointLimitsTask",
    "JointVelocityZeroTask",
    "MinAltitudeTask",
    "RigidGraspTask",
    "StaleDepthHoldTask",
    "altitude_is_fresh",
]
