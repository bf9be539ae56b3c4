# Mission 1, first action: safe waypoint navigation of the UVMS (minimum altitude from the
# altimeter, arm joint limits), then stop. Landing and manipulation extend this hierarchy.
mission: uvms
description: Safe navigation from [8.5, 38.5, -36] to the waypoint [10.5, 37.5, -38].
duration_s: 30.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
