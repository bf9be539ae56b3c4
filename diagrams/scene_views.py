"""Camera views framed on the work, computed from a scene's own geometry (its plant at given positions):
the opening view of every recording, and one view per phase for the report's screenshots (mission 1:
navigation from above and behind, landing from the side, manipulation close; the cell: the arms, and
the object in their hands close).

A view looks at the centre of the points it frames from a direction (expressed in the vehicle frame V
for mission 1, so the views follow the vehicle; in the world for the cell), at the distance where
those points fill ``fill`` of the image height (``fit_view``), as seen by a pinhole camera of vertical
field of view ``fov_y_rad``. Meshcat's camera has a 75 deg vertical field of view, the report's VTK
camera 45 deg: each view is fitted for the camera that shows it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MESHCAT_FOV_Y_RAD = np.deg2rad(75.0)
"""Vertical field of view of Meshcat's default perspective camera."""
OPENING_FILL = 0.62
"""The opening view's robot (its hull box and link origins, padded) spans this fraction of the image height:
the robot's own pixels then span about half of it (the issue asks for at least a third)."""
MAX_WIDTH_FILL = 0.9
"""A view backs off until its points span at most this fraction of the width of a 4:3 image."""
PAD_M = 0.08
"""Half-thickness added around the framed points (link origins: the links' meshes reach beyond them)."""


@dataclass(frozen=True)
class View:
    """A camera at ``eye_W`` looking at ``target_W`` (world frame, z up) [m]."""

    eye_W: np.ndarray
    target_W: np.ndarray

    def X_WC(self) -> np.ndarray:
        """The camera pose (4 x 4) in Drake's camera convention: +x right, +y down, +z forward."""
        return look_at(self.eye_W, self.target_W)


def look_at(eye, target) -> np.ndarray:
    """``X_WC`` of a camera at ``eye`` looking at ``target`` with world z up (Drake's camera frame:
    +x right, +y down, +z forward)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:  # looking straight down or up: any right will do
        right = np.cross(forward, [1.0, 0.0, 0.0])
    right /= np.linalg.norm(right)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([right, np.cross(forward, right), forward])
    X[:3, 3] = eye
    return X


def _padded(points_W: np.ndarray, pad_m: float) -> np.ndarray:
    """The points and the corners of a cube of half-side ``pad_m`` about each."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * pad_m
    return (points_W[:, None, :] + corners[None]).reshape(-1, 3)


def image_extent(points_W, eye_W, target_W, fov_y_rad: float, aspect: float = 4 / 3) -> tuple[float, float]:
    """Fractions of the image height and width that ``points_W`` span, seen from ``eye_W`` looking at
    ``target_W`` (points behind the camera count as filling the whole image)."""
    X = look_at(eye_W, target_W)
    p_C = (np.asarray(points_W, float) - X[:3, 3]) @ X[:3, :3]
    if np.any(p_C[:, 2] <= 1e-6):
        return np.inf, np.inf
    u, v = p_C[:, 0] / p_C[:, 2], p_C[:, 1] / p_C[:, 2]
    half_h = np.tan(fov_y_rad / 2)
    return float(np.ptp(v) / (2 * half_h)), float(np.ptp(u) / (2 * half_h * aspect))


def fit_view(
    points_W,
    direction_W,
    fill: float,
    fov_y_rad: float,
    pad_m: float = PAD_M,
    target_W=None,
) -> View:
    """The view from ``direction_W`` (from the target towards the eye) at the distance where the padded
    ``points_W`` span ``fill`` of the image height (or ``MAX_WIDTH_FILL`` of its width, whichever is
    reached first), looking at their bounding box's centre (or ``target_W``)."""
    points = _padded(np.atleast_2d(np.asarray(points_W, float)), pad_m)
    if target_W is None:
        target = 0.5 * (points.min(axis=0) + points.max(axis=0))
    else:
        target = np.asarray(target_W, float)
    d = np.asarray(direction_W, float)
    d = d / np.linalg.norm(d)
    distance = _fit_distance(points, target, d, fill, fov_y_rad)
    if target_W is None:  # centre the points' image (perspective moves the box centre's image off centre)
        for _ in range(4):
            X = look_at(target + distance * d, target)
            p_C = (points - X[:3, 3]) @ X[:3, :3]
            u, v = p_C[:, 0] / p_C[:, 2], p_C[:, 1] / p_C[:, 2]
            shift_C = 0.5 * np.array([u.min() + u.max(), v.min() + v.max(), 0.0]) * distance
            target = target + X[:3, :3] @ shift_C
            distance = _fit_distance(points, target, d, fill, fov_y_rad)
    return View(target + distance * d, target)


def _fit_distance(points, target, d, fill: float, fov_y_rad: float) -> float:
    """The distance along ``d`` from ``target`` at which ``points`` span ``fill`` of the height (or
    ``MAX_WIDTH_FILL`` of the width)."""

    def too_big(distance: float) -> bool:
        h, w = image_extent(points, target + distance * d, target, fov_y_rad)
        return h > fill or w > MAX_WIDTH_FILL

    near, far = 0.05, 0.1
    while too_big(far) and far < 1e3:
        near, far = far, 2 * far
    for _ in range(40):  # bisection: the extent shrinks as the camera backs off
        mid = 0.5 * (near + far)
        near, far = (mid, far) if too_big(mid) else (near, mid)
    return far


# ----- the scenes' points ------------------------------------------------------------------------
def body_origins_W(plant, q, instances) -> np.ndarray:
    """World positions [m] of the origins of every body of the model ``instances`` at plant positions
    ``q``."""
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q, float))
    points = []
    for instance in instances:
        for index in plant.GetBodyIndices(instance):
            points.append(plant.EvalBodyPoseInWorld(context, plant.get_body(index)).translation())
    return np.array(points)


def uvms_points_W(uvms, q) -> dict[str, np.ndarray]:
    """Mission 1's points at plant positions ``q``: ``vehicle`` (the hull box's corners),
    ``arm`` (the arm's body origins and the tool), ``robot`` (both), ``nodule`` (its centre) and
    ``below`` (the seabed under the hull's corners)."""
    from diagrams.plants.uvms import HULL_CENTRE_V, HULL_SIZE_M

    context = uvms.plant.CreateDefaultContext()
    uvms.plant.SetPositions(context, np.asarray(q, float))
    X_WV = uvms.plant.EvalBodyPoseInWorld(context, uvms.vehicle_body)
    half = np.asarray(HULL_SIZE_M) / 2
    corners_V = np.array(
        [
            np.asarray(HULL_CENTRE_V) + half * [sx, sy, sz]
            for sx in (-1, 1)
            for sy in (-1, 1)
            for sz in (-1, 1)
        ]
    )
    vehicle = np.array([X_WV.multiply(c) for c in corners_V])
    arm = [
        uvms.plant.EvalBodyPoseInWorld(context, uvms.plant.get_body(i)).translation()
        for i in uvms.plant.GetBodyIndices(uvms.model_instance)
        if i != uvms.vehicle_body.index()
    ]
    arm.append(uvms.tool_frame.CalcPoseInWorld(context).translation())
    arm = np.array(arm)
    below = vehicle[:4].copy()
    below[:, 2] = [uvms.terrain.height_m(x, y) for x, y in below[:, :2]]
    return {
        "vehicle": vehicle,
        "arm": arm,
        "robot": np.vstack([vehicle, arm]),
        "nodule": np.asarray(uvms.nodule_p_W, float)[None],
        "below": below,
        "R_WV": X_WV.rotation().matrix(),
    }


UVMS_DIRECTIONS_V = {
    "opening": np.array([-0.4, -1.0, 1.1]),
    "navigation": np.array([-1.0, -0.35, 0.85]),
    "landing": np.array([0.1, -1.0, 0.12]),
    "manipulation": np.array([0.5, -1.0, 0.55]),
}
"""Where each of mission 1's views looks from, in the vehicle frame V (x forward, y left, z up):
the opening from behind, the right and above; navigation from above and behind; landing from the
right side, nearly level; manipulation from ahead and to the right."""
UVMS_FILL = {"opening": OPENING_FILL, "navigation": 0.4, "landing": 0.45, "manipulation": 0.5}
"""Fraction of the image height each view's points span."""


def uvms_view(uvms, q, phase: str, fov_y_rad: float = MESHCAT_FOV_Y_RAD) -> View:
    """Mission 1's view of ``phase`` (a key of ``UVMS_DIRECTIONS_V``) at plant positions ``q``: the
    whole robot (opening, navigation), the robot and the seabed under it (landing), the arm and
    the nodule (manipulation)."""
    p = uvms_points_W(uvms, q)
    points = {
        "opening": p["robot"],
        "navigation": p["robot"],
        "landing": np.vstack([p["robot"], p["below"]]),
        "manipulation": np.vstack([p["arm"], p["nodule"]]),
    }[phase]
    return fit_view(points, p["R_WV"] @ UVMS_DIRECTIONS_V[phase], UVMS_FILL[phase], fov_y_rad)


CELL_DIRECTIONS_W = {"opening": np.array([1.0, -1.0, 0.75]), "manipulation": np.array([0.3, -1.0, 0.8])}
"""Where the cell's views look from (world): the opening from the front right and above, obliquely
along the line of the two bases (so the arms fill the height, not only the width), the manipulation
from the front."""
CELL_FILL = {"opening": 0.85, "manipulation": 0.7}
CELL_PAD_M = 0.12
"""The Panda's links reach about this far beyond their origins."""


def cell_view(cell, q, phase: str, fov_y_rad: float = MESHCAT_FOV_Y_RAD) -> View:
    """The cell's view of ``phase`` (``opening``: both arms; ``manipulation``: the tools and the
    object close) at plant positions ``q``."""
    context = cell.plant.CreateDefaultContext()
    cell.plant.SetPositions(context, np.asarray(q, float))
    if phase == "opening":
        points = body_origins_W(cell.plant, q, cell.arms.values())
    else:
        points = np.array(
            [cell.tool_frames[a].CalcPoseInWorld(context).translation() for a in cell.tool_frames]
            + [cell.plant.EvalBodyPoseInWorld(context, cell.object_body).translation()]
        )
        points = np.vstack([points, points + [0.0, 0.0, 0.25]])  # the hands above the tool points
    return fit_view(points, CELL_DIRECTIONS_W[phase], CELL_FILL[phase], fov_y_rad, pad_m=CELL_PAD_M)


def set_opening_view(meshcat, view: View) -> None:
    """Meshcat's camera (the recording's opening view) at ``view``."""
    meshcat.SetCameraPose(np.asarray(view.eye_W, float), np.asarray(view.target_W, float))
