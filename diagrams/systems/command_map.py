"""How a controller's command ``ydot`` drives a plant's generalized velocities: ``v = M(q) ydot``.

The integrator and the snapshot builder use the same map, so the Jacobians the tasks see
(``J_WF M``) describe exactly the motion the integrator produces.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context


class JointCommandMap:
    """``ydot`` are joint rates [rad/s] of the plant velocities ``velocity_indices``."""

    def __init__(self, plant: MultibodyPlant, velocity_indices, labels: tuple[str, ...] | None = None):
        self.plant = plant
        self.velocity_indices = np.asarray(velocity_indices, dtype=int)
        self.n = len(self.velocity_indices)
        self.labels = labels or tuple(f"ydot{i}" for i in range(self.n))
        self._M = np.zeros((plant.num_velocities(), self.n))
        self._M[self.velocity_indices, np.arange(self.n)] = 1.0
        self.identity = bool(np.array_equal(self._M, np.eye(plant.num_velocities())))
        """``M = I`` (the command is the plant's whole velocity vector): ``J M`` is ``J`` itself."""

    def velocity_matrix(self, plant_context: Context) -> np.ndarray:
        """``M`` (nv x n) with ``v = M ydot``."""
        return self._M


class VehicleArmCommandMap:
    """UVMS: ``ydot = [qdot (arm) [rad/s]; omega_V [rad/s]; v_V [m/s]]``, the vehicle twist
    expressed in the vehicle frame V (angular first, as every twist here).

    Drake's floating joint velocities are ``[omega_WV; v_WV]`` in W, so the vehicle columns
    of ``M`` are ``R_WV`` blocks.
    """

    def __init__(self, plant: MultibodyPlant, vehicle_body, arm_velocity_indices, vehicle_velocity_indices):
        self.plant = plant
        self.vehicle_body = vehicle_body
        self.arm = np.asarray(arm_velocity_indices, dtype=int)
        vehicle = np.asarray(vehicle_velocity_indices, dtype=int)
        self.w = vehicle[:3]
        self.v = vehicle[3:]
        self.n_arm = len(self.arm)
        self.n = self.n_arm + 6
        self.identity = False
        # The fixed part of M, built once: M is needed every control step (integrator, drift
        # observer, every snapshot frame). Drake's floating joint keeps omega and v contiguous,
        # so the R_WV blocks are slices (plain slicing, not fancy indexing, every step).
        self._M0 = np.zeros((plant.num_velocities(), self.n))
        self._M0[self.arm, np.arange(self.n_arm)] = 1.0
        for block in (self.w, self.v):
            if not np.array_equal(block, np.arange(block[0], block[0] + 3)):
                raise ValueError(f"vehicle velocity indices {list(block)} are not contiguous")
        self._w_rows = slice(int(self.w[0]), int(self.w[0]) + 3)
        self._v_rows = slice(int(self.v[0]), int(self.v[0]) + 3)
        self._w_cols = slice(self.n_arm, self.n_arm + 3)
        self._v_cols = slice(self.n_arm + 3, self.n)
        self.labels = tuple(f"qdot{i + 1}" for i in range(self.n_arm)) + (
            "wx_V",
            "wy_V",
            "wz_V",
            "vx_V",
            "vy_V",
            "vz_V",
        )

    def R_WV(self, plant_context: Context) -> np.ndarray:
        return self.plant.EvalBodyPoseInWorld(plant_context, self.vehicle_body).rotation().matrix()

    def velocity_matrix(self, plant_context: Context) -> np.ndarray:
        R = self.R_WV(plant_context)
        M = self._M0.copy()
        M[self._w_rows, self._w_cols] = R
        M[self._v_rows, self._v_cols] = R
        return M
