"""Geometry shared by missions 2 and 3: grasp goals on the bar and the goal of the carried object."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from controllers.se3 import inverse, pose


def rotation_y(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


@dataclass(frozen=True)
class GraspGeometry:
    """The bar of length ``length_m`` at ``X_WO`` and the tool goals on its two ends.

    The left arm takes the end at ``-length/2`` along the object's x axis, the right arm the
    end at ``+length/2``; each goal orientation is the tool's initial orientation rotated by
    ``tilt_rad`` about the tool's own y axis.
    """

    X_WO: np.ndarray
    length_m: float
    tilt_rad: float

    def grasp_point_W(self, arm: str) -> np.ndarray:
        sign = -1.0 if arm == "left" else 1.0
        return self.X_WO[:3, 3] + sign * 0.5 * self.length_m * self.X_WO[:3, 0]

    def tool_goal(self, arm: str, X_WT0: np.ndarray) -> np.ndarray:
        """``X_WG`` of the arm's tool: at its grasp point, initial orientation tilted about y."""
        return pose(X_WT0[:3, :3] @ rotation_y(self.tilt_rad), self.grasp_point_W(arm))


def grasp_offsets(X_WO: np.ndarray, tool_poses: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``X_TO`` of each tool at the grasp instant (object frame fixed in each tool frame)."""
    return {arm: inverse(X_WT) @ X_WO for arm, X_WT in tool_poses.items()}
