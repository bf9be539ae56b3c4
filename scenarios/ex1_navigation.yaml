# Mission 1, first action only: safe waypoint navigation of the UVMS (minimum altitude from the
# altimeter, horizontal attitude, arm joint limits), then stop. scenarios/ex1.yaml is the whole mission.
mission: uvms
description: Safe navigation from [8.5, 38.5, -36] to the waypoint [10.5, 37.5, -38].
expect: {goal: reached}
duration_s: 30.0
uvms:
  plan: navigation
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
