# Mission 1, Q5 with the lab's setup: the lab's start and waypoint, the project's gated landing, and no
# workspace task: the vehicle lands where the waypoint put it and the tool reaches for the nodule from
# there (the answer to Q5, and the reason for Q6). ex1 is the same mission with the workspace task.
mission: uvms
description: "Q5: the lab's waypoint, no workspace task: how far the tool gets."
expect: {goal: not_reached, because: "the lab's setup: the base lands out of the arm's reach, no workspace task (Q5)"}
duration_s: 45.0
uvms:
  eta0: [8.5, 38.5, -36.0, 0.0, -0.06, 0.5]
  navigation_goal: [10.5, 37.5, -38.0, 0.0, -0.06, 0.5]
  navigation_tolerance: {position_m: 0.05, orientation_rad: 0.02}
  current_m_s: [0.0, 0.1, 0.0]
  alignment: {gain_1_s: 0.1, min_rate_rad_s: 0.05}
  landing: {gated: true}
  workspace: {enabled: false}
