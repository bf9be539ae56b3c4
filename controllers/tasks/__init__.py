"""The task library shared by all missions: one small class per objective."""

from controllers.tasks.frame_tasks import FramePoseTask, FrameTwistTask, RigidGraspTask
from controllers.tasks.joint_tasks import JointLimitsTask, JointVelocityZeroTask
from controllers.tasks.min_altitude import MinAltitudeTask

__all__ = [
    "FramePoseTask",
    "FrameTwistTask",
    "JointLimitsTask",
    "JointVelocityZeroTask",
    "MinAltitudeTask",
    "RigidGraspTask",
]
