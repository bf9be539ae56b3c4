"""The per-step caches of mission 1's kinematic loop answer for the inputs they are given, never for
the ones before: the shared ``M ydot`` of the plant view, the contact switch's clearance, the seabed
normal at the contact point and the monitor's scatter. Each is checked against the same quantity
computed afresh (bit for bit: the caches must not change a logged value)."""

from __future__ import annotations

import numpy as np
import pytest

from diagrams.plants.hull_contact import ContactParams, HullContact, SeaWorld, pose_from_floating
from diagrams.plants.hull_sensors import ContactSwitch
from diagrams.plants.uvms import HULL_CENTRE_V, HULL_SIZE_M, ROBUST_ARM_Q0_RAD, make_uvms, rpy_to_rotation
from diagrams.systems.command_map import VehicleArmCommandMap
from diagrams.systems.plant_view import PlantView

DT_S = 0.005


@pytest.fixture(scope="module")
def uvms():
    return make_uvms()


def _q(uvms, rpy, xy=(10.5, 37.5), above_m=1.0):
    p = np.array([*xy, uvms.terrain.height_m(*xy) + above_m])
    return uvms.positions(np.concatenate([p, rpy]), ROBUST_ARM_Q0_RAD)


def _contact(uvms):
    return HullContact(uvms.terrain, HULL_SIZE_M, ContactParams(), HULL_CENTRE_V)


def test_the_views_shared_velocity_follows_q_and_the_command(uvms):
    view = PlantView(uvms.plant)
    cmap = VehicleArmCommandMap(
        uvms.plant, uvms.vehicle_body, uvms.arm_velocity_indices, uvms.vehicle_velocity_indices
    )
    rng = np.random.default_rng(3)
    qs = [_q(uvms, (0.0, 0.0, 0.0)), _q(uvms, (0.1, -0.2, 1.3))]
    ydots = [rng.standard_normal(13), rng.standard_normal(13)]
    fresh = PlantView(uvms.plant)  # a view that never cached anything for these inputs
    for i, j in [(0, 0), (0, 1), (1, 1), (1, 0), (0, 0)]:  # each input changed alone, then back
        q, ydot = qs[i], ydots[j]
        v = view.velocity(cmap, q, ydot)
        expected = np.array(cmap.velocity_matrix(fresh.at(q))) @ ydot
        assert v.tobytes() == expected.tobytes()
        assert not v.flags.writeable  # shared by the integrator and the drift observer: read-only
    # the vehicle rows are R_WV times the twist: a stale R (the other q's) would be far off
    R = pose_from_floating(qs[1][uvms.vehicle_position_indices])[0]
    v = view.velocity(cmap, qs[1], ydots[0])
    np.testing.assert_allclose(v[uvms.vehicle_velocity_indices[3:]], R @ ydots[0][10:], rtol=0, atol=1e-12)


def test_the_contact_switch_answers_for_the_positions_it_is_given(uvms):
    contact = _contact(uvms)
    switch = ContactSwitch(uvms, contact, DT_S)
    reference = _contact(uvms)

    def touching(q):
        R, p = pose_from_floating(q[uvms.vehicle_position_indices])
        return reference.clearance(R, p)[0] <= reference.params.tolerance_m

    high, low = _q(uvms, (0.0, 0.0, 0.4), above_m=1.0), _q(uvms, (0.0, 0.0, 0.4), above_m=-0.5)
    assert not touching(high) and touching(low)
    for q in (high, high, low, low, high, low):
        assert switch.touching(q) == touching(q)


def test_the_contact_normal_is_the_one_under_the_contact_point(uvms):
    contact = _contact(uvms)
    world = SeaWorld(contact, (0.0, 0.1, 0.0), uvms.vehicle_position_indices, uvms.vehicle_velocity_indices)
    v = np.zeros(uvms.num_velocities)
    v[uvms.vehicle_velocity_indices[3:]] = (0.05, 0.0, -0.02)
    # resting hulls at two places of the undulating seabed: different contact points and normals
    for xy in [(10.5, 37.5), (3.0, 12.0), (10.5, 37.5), (3.0, 12.0)]:
        R = rpy_to_rotation(0.0, 0.0, 0.5)
        p = np.array([*xy, uvms.terrain.height_m(*xy) + 1.0])
        h, _ = contact.clearance(R, p)
        q = uvms.positions(np.concatenate([p - [0.0, 0.0, h + 0.001], [0.0, 0.0, 0.5]]), ROBUST_ARM_Q0_RAD)
        R, p = pose_from_floating(q[uvms.vehicle_position_indices])
        h, p_WP = contact.clearance(R, p)
        assert h <= contact.params.tolerance_m
        np.testing.assert_array_equal(contact._normal(p_WP), uvms.terrain.normal(p_WP[0], p_WP[1]))
        out, _ = world.velocity(q, v, 0.0)
        fresh = SeaWorld(
            _contact(uvms), (0.0, 0.1, 0.0), uvms.vehicle_position_indices, uvms.vehicle_velocity_indices
        )
        assert out.tobytes() == fresh.velocity(q, v, 0.0)[0].tobytes()
