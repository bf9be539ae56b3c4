# Mission 2 under stress: the object goal sits at the edge of the right arm's workspace, so
# during the carry the right arm runs into several joint limits while the rigid grasp holds.
mission: bimanual
description: Carry to [1.065, 0.225, 0.348], beside the right base; the right arm's shoulder and elbow limits activate.
expect: {goal: not_reached, because: "the right arm's joint limits stop the bar short of its goal"}
dt_s: 0.005
duration_s: 25.0
cell:
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.10
  grasp_tilt_deg: 30.0
  object_goal_m: [1.065, 0.225, 0.348]
  joint_limits:
    gain_1_s: 0.25
  min_altitude:
    gain_1_s: 0.5
  # The left arm passes close to a singular configuration on the way: at the default 0.2 m/s
  # its joints accelerate up to 3.7 rad/s^2 (0.019 rad/s per step); 0.12 m/s keeps every
  # step's command change within 0.01 rad/s.
  object_pose:
    max_linear_m_s: 0.12
