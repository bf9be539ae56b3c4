# Mission 1's navigation over relief: a long, low route to the lab's waypoint (from 5 m west-north-west
# of it, 1.3 m above the seabed) with a ridge across it (part of the seabed model, in the playback), so
# that the minimum altitude (0.8 m, buffer 0.3 m, from the altimeter) activates and holds the vehicle
# above it while the waypoint task pulls it along. The lab's own route (ex1) never comes near the minimum.
mission: uvms
description: "Safe navigation over a 0.65 m ridge across a low route to the waypoint: the minimum altitude acts."
expect: {goal: reached}
duration_s: 30.0
uvms:
  plan: navigation
  eta0: [6.0, 39.75, -37.7, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  current_m_s: [0.0, 0.1, 0.0]
  terrain:
    ridges:
      # the crest across the route (direction 1.107 rad: the route's + 90 deg), 55 % of the way along it
      - {height_m: 0.65, width_m: 0.8, point_m: [8.475, 38.5125], direction_rad: 1.107}
