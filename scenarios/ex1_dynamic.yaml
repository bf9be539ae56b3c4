# Mission 1 (exercise 1) as a physical mission: the nominal ex1 on the dynamic UVMS (a hull of the
# Girona 500's class with mass, added mass and drag in water, eight thrusters, the arm's actuators,
# and the seabed as Drake contact). The 0.1 m/s current drags the hull at all times; the TPIK is the
# same, its command tracked by the whole-body controller at the plant rate.
# Changes from ex1, because the vehicle now has mass, drag and finite thrust: the vehicle's speeds
# are what eight T200 can push through the water (terminal speeds about 0.3-0.4 m/s); the drift
# observer is off (the low-level controller's integral rejects the current, and the observer would
# read its tracking lag as a current); the landing turns the hull parallel to the seabed the beams
# see (8.5 deg under the landing spot: a hull held at the waypoint's pitch touches down on a corner
# and tips about 12 deg onto its skids), so the horizontal-attitude limit is 0.3 rad.
mission: uvms
description: ex1 on the dynamic UVMS (thrusters, hydrodynamics, current, contact with the seabed).
expect: {goal: reached}
duration_s: 120.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 0.1, min_rate_rad_s: 0.05}
  landing: {gated: true, attitude: seabed, max_speed_m_s: 0.1, hold_max_speed_m_s: 0.15}
  horizontal_attitude: {max_rad: 0.3, buffer_rad: 0.1}
  workspace: {enabled: true, max_speed_m_s: 0.15}
  vehicle_pose: {gain_1_s: 0.5, max_linear_m_s: 0.15, max_angular_rad_s: 0.15}
  min_altitude: {h_min_m: 0.8, buffer_m: 0.3, gain_1_s: 0.5, max_speed_m_s: 0.15}
  drift_observer: {enabled: false}
  plant:
    mode: dynamic
    # Once the skids carry load the thrusters hold the hull's pose at that first load (roll, pitch,
    # yaw, x, y), damp its heave (no load at rest: the seabed carries the net weight) and press it
    # down with 10 N: the seabed under the hull is rough (its pads first touch a ridge), and a hull
    # left free pivots onto its pads and rocks (0.9 deg, 16 mm from the first load).
    controller:
      landed_hold_attitude: true
      landed_hold_kp_1_s2: 1000.0
      landed_hold_kd_1_s: 44.0
      landed_heave_kd_1_s: 10.0
      landed_zero_twist: true
      landed_press_n: 10.0
