"""The sea current moves the floating vehicle while it is not landed, and not once it rests."""

from __future__ import annotations

import numpy as np

from diagrams.missions.uvms import sea_current
from diagrams.plants.uvms import ROBUST_ARM_Q0_RAD, make_uvms

CURRENT_W = np.array([0.1, -0.05, 0.02])


def _vehicle_at_altitude(uvms, altitude_m: float) -> np.ndarray:
    """Plant positions with the hull bottom ``altitude_m`` above the seabed, level."""
    x, y = 10.5, 37.5
    z_bottom = uvms.terrain.height_m(x, y) + altitude_m
    z_origin = z_bottom - uvms.hull_bottom_p_V[2]
    return uvms.positions(np.array([x, y, z_origin, 0.0, 0.0, 0.3]), ROBUST_ARM_Q0_RAD)


def test_current_drives_the_floating_vehicle_in_world_frame():
    uvms = make_uvms()
    disturbance = sea_current(uvms, CURRENT_W, landed_altitude_m=0.05)
    v = disturbance(_vehicle_at_altitude(uvms, 2.0), 0.0)
    np.testing.assert_array_equal(v[uvms.vehicle_velocity_indices[3:]], CURRENT_W)
    np.testing.assert_array_equal(np.delete(v, uvms.vehicle_velocity_indices[3:]), 0.0)


def test_landed_vehicle_holds_against_the_current():
    uvms = make_uvms()
    disturbance = sea_current(uvms, CURRENT_W, landed_altitude_m=0.05)
    np.testing.assert_array_equal(disturbance(_vehicle_at_altitude(uvms, 0.02), 0.0), 0.0)
    assert np.any(disturbance(_vehicle_at_altitude(uvms, 0.08), 0.0) != 0.0)


def test_no_current_is_no_disturbance():
    uvms = make_uvms()
    disturbance = sea_current(uvms, np.zeros(3), landed_altitude_m=0.05)
    np.testing.assert_array_equal(disturbance(_vehicle_at_altitude(uvms, 2.0), 0.0), 0.0)
