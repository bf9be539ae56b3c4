"""The UVMS's world in the kinematic plant: the sea current, always on, and the hull's seabed contact.

Plain numpy on the analytic ``Terrain`` (no Drake). The hull is the box ``HULL_SIZE_M`` centred at
``HULL_CENTRE_V``; its bottom face is sampled on a grid (corners and edges included). Per control step
(:meth:`SeaWorld.velocity`), given the vehicle twist the command asks for:

- the current ``c`` [m/s, world] is added to the vehicle's linear velocity, whatever its altitude;
- the hull touches the seabed when its clearance (smallest vertical distance of a bottom-face point above
  the terrain) is at most ``tolerance_m``. Then, with ``P`` the lowest point, ``n`` the seabed's upward
  normal there and ``v_P`` the point's velocity (command + current), a quasi-static force balance in
  velocity units (a velocity ``v`` asked of the thrusters, or the current's, stands for the force
  ``D v``, ``D`` the linear drag [N s/m]; a landed vehicle rests with its weight in water ``W`` [N],
  ``w = W / D``): the normal force is ``N = w n_z - n . v_P``; ``N < 0`` lifts the hull off (free);
  otherwise the tangential force ``g = v_P,t - w (e_z - n_z n)`` (the push along the seabed and the
  weight's pull down the slope) is held by static friction (the twist is zero) while ``|g| <= mu N``;
  beyond, the vehicle slides with ``g (1 - mu N / |g|)`` and does not turn (a kinematic
  simplification: the hull does not pivot about its contact point);
- after the step (:meth:`SeaWorld.correct`), a hull point below the seabed lifts the vehicle by that depth:
  the seabed is rigid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controllers.se3 import cross3
from diagrams.plants.terrain import Terrain

WORLD_SIGNALS = ("current_x_m_s", "current_y_m_s", "current_z_m_s", "in_contact", "hull_clearance_m")
"""What :meth:`SeaWorld.velocity` reports per step: the current applied (world) [m/s], 1 while the
contact holds or slides the vehicle (0 when free or lifting off), and the hull clearance [m]."""


@dataclass(frozen=True)
class ContactParams:
    """The hull-seabed contact (units in the names)."""

    friction_coefficient: float = 0.5
    """Static (and sliding) friction coefficient of the hull's skids on the seabed [-]."""
    submerged_weight_n: float = 200.0
    """Weight minus buoyancy of the vehicle [N]: what presses a landed vehicle on the seabed."""
    linear_drag_n_s_m: float = 500.0
    """Linear drag coefficient [N s/m]: a velocity v (command or current) stands for a force D v."""
    tolerance_m: float = 0.002
    """The hull touches when its clearance is at most this [m]."""

    def __post_init__(self) -> None:
        for name in ("friction_coefficient", "submerged_weight_n"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        for name in ("linear_drag_n_s_m", "tolerance_m"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")

    @property
    def friction_speed_m_s(self) -> float:
        """The largest horizontal push (command + current) [m/s] a vehicle resting on level ground holds."""
        return self.friction_coefficient * self.submerged_weight_n / self.linear_drag_n_s_m


def hull_bottom_points_V(hull_size_m, hull_centre_V=(0.0, 0.0, 0.0), nx: int = 9, ny: int = 5) -> np.ndarray:
    """Grid of the hull's bottom face in V [m], shape (3, nx * ny), corners and edges included."""
    lx, ly, lz = (float(c) for c in hull_size_m)
    cx, cy, cz = (float(c) for c in hull_centre_V)
    xs, ys = cx + np.linspace(-lx / 2, lx / 2, nx), cy + np.linspace(-ly / 2, ly / 2, ny)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    return np.stack([X.ravel(), Y.ravel(), np.full(X.size, cz - lz / 2)])


def pose_from_floating(qv) -> tuple[np.ndarray, np.ndarray]:
    """``(R_WV, p_WV)`` of a quaternion floating joint's positions ``[qw qx qy qz x y z]`` (normalised)."""
    w, x, y, z, px, py, pz = np.asarray(qv, dtype=float).tolist()  # plain floats, as float(c) gives them
    s = 2.0 / (w * w + x * x + y * y + z * z)
    R = np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
            [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
            [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)],
        ]
    )
    return R, np.array([px, py, pz])


_E_Z = np.array([0.0, 0.0, 1.0])
_E_Z.setflags(write=False)


class HullContact:
    """Clearance of the hull's bottom face over ``terrain`` and the contact rule (module docstring)."""

    def __init__(
        self,
        terrain: Terrain,
        hull_size_m,
        params: ContactParams = ContactParams(),
        hull_centre_V=(0.0, 0.0, 0.0),
        grid=(9, 5),
    ):
        self.terrain = terrain
        self.params = params
        self.points_V = hull_bottom_points_V(hull_size_m, hull_centre_V, *grid)
        self._last: tuple = (b"", None)
        self._last_normal: tuple = (b"", None)

    def clearance(self, R_WV: np.ndarray, p_WV: np.ndarray) -> tuple[float, np.ndarray]:
        """``(clearance_m, p_WP)``: the smallest height of a bottom-face point above the seabed [m]
        (negative: below it) and that point in W [m]."""
        key = R_WV.tobytes() + p_WV.tobytes()
        if self._last[0] == key:  # the integrator and the contact switch ask at the same pose
            return self._last[1]
        P = R_WV @ self.points_V + p_WV[:, None]
        gap = P[2] - self.terrain.height_m(P[0], P[1])
        k = int(np.argmin(gap))
        out = (float(gap[k]), P[:, k])
        self._last = (key, out)
        return out

    def constrain(
        self, R_WV: np.ndarray, p_WV: np.ndarray, w_W: np.ndarray, v_W: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, bool, float]:
        """The vehicle twist the contact allows for the asked ``(w_W [rad/s], v_W [m/s])`` (world, the
        origin's velocity), whether the contact acts (holds or slides it), and the clearance [m]."""
        h, p_WP = self.clearance(R_WV, p_WV)
        if h > self.params.tolerance_m:
            return w_W, v_W, False, h
        v_P = v_W + cross3(w_W, p_WP - p_WV)
        n = self._normal(p_WP)
        p = self.params
        w = p.submerged_weight_n / p.linear_drag_n_s_m  # the weight as a velocity [m/s]
        v_n = float(n @ v_P)
        normal = w * float(n[2]) - v_n  # the contact's normal force / D [m/s]
        if normal < 0.0:  # the command pulls the hull off harder than its weight presses it
            return w_W, v_W, False, h
        # tangential force / D: the command and the current, and the weight's pull down the slope
        g = v_P - v_n * n - w * (_E_Z - float(n[2]) * n)
        push = math.sqrt(g.dot(g))  # np.linalg.norm's own sum, without its overhead
        limit = p.friction_coefficient * normal
        zero = np.zeros(3)
        if push <= limit:
            return zero, zero, True, h
        return zero, g * (1.0 - limit / push), True, h

    def _normal(self, p_WP: np.ndarray) -> np.ndarray:
        """The seabed's upward normal under ``p_WP`` (read-only; a resting hull asks at the same point
        every step)."""
        key = p_WP.tobytes()
        if self._last_normal[0] != key:
            n = self.terrain.normal(p_WP[0], p_WP[1])
            n.setflags(write=False)
            self._last_normal = (key, n)
        return self._last_normal[1]

    def penetration_m(self, R_WV: np.ndarray, p_WV: np.ndarray) -> float:
        """How deep the lowest bottom-face point is below the seabed [m] (0 when above it)."""
        return max(0.0, -self.clearance(R_WV, p_WV)[0])


class SeaWorld:
    """The current and the contact acting on the UVMS in the kinematic integrator (a ``World``).

    ``current_W`` [m/s, world]; ``vehicle_position_indices`` (7: quaternion, position) and
    ``vehicle_velocity_indices`` (6: ``[w_WV; v_WV]``) locate the floating vehicle in plant q and v.
    """

    size = len(WORLD_SIGNALS)

    def __init__(self, contact: HullContact, current_W, vehicle_position_indices, vehicle_velocity_indices):
        self.contact = contact
        self.current_W = np.array(current_W, dtype=float).reshape(3)
        if not np.all(np.isfinite(self.current_W)):
            raise ValueError(f"current_m_s must be finite, got {self.current_W}")
        self._q = np.asarray(vehicle_position_indices, dtype=int)
        v = np.asarray(vehicle_velocity_indices, dtype=int)
        self._w, self._v = _as_slice(v[:3]), _as_slice(v[3:])
        self._margin_m = 0.05

    def velocity(self, q: np.ndarray, v: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Plant velocities after the current and the contact act on the commanded ``v``, and the
        step's :data:`WORLD_SIGNALS`."""
        R, p = pose_from_floating(q[self._q])
        v = v.copy()
        v[self._v] += self.current_W
        w_W, v_W, held, h = self.contact.constrain(R, p, v[self._w], v[self._v])
        v[self._w], v[self._v] = w_W, v_W
        signals = np.array([*self.current_W, 1.0 if held else 0.0, h])
        return v, signals

    def correct(self, q_next: np.ndarray, clearance_before_m: float) -> np.ndarray:
        """``q_next`` with the vehicle lifted out of the seabed if a step took a hull point into it."""
        if clearance_before_m > self._margin_m:
            return q_next  # one step cannot cover the margin: nothing can be below the seabed
        R, p = pose_from_floating(q_next[self._q])
        depth = self.contact.penetration_m(R, p)
        if depth > 0.0:
            q_next = q_next.copy()
            q_next[self._q[6]] += depth
        return q_next


def _as_slice(indices: np.ndarray):
    """``indices`` as a slice when they are contiguous (cheaper to index with), else themselves."""
    i0 = int(indices[0])
    if np.array_equal(indices, np.arange(i0, i0 + len(indices))):
        return slice(i0, i0 + len(indices))
    return indices
