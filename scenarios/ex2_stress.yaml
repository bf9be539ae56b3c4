# Mission 2 under stress: the object goal sits beside the right base, inside the right arm's
# reach only with its elbow folded past its limit. During the carry the right elbow (q4) enters
# its joint-limit buffer, then, as the bar presses on toward the base, the right shoulder (q2,
# leaning back toward -1.76 rad) too: both rows are above activation 0.5 together from 16.5 s
# while the rigid grasp holds (expect.safety_active: a run where either stays below 0.5 exits 1),
# until the bar creeps to a stop 0.154 m short and the stall watch (bimanual.stall_*, 1 mm in 2 s)
# ends the carry at 17.84 s: "goal not reached: stalled". A goal that pushes the shoulder in
# faster (e.g. [1.16, 0.15, 0.28]) drives both rows higher but jolts the command by 0.066 rad/s in
# one step as q2 enters its buffer at 0.47 rad/s; this one enters it slowly and keeps every step's
# change within 0.01 rad/s.
mission: bimanual
description: Carry to [1.05, 0.2, 0.35], beside the right base; the right arm's elbow (q4) and shoulder (q2) limits activate.
expect: {goal: not_reached, because: "the right elbow and shoulder limits stop the bar short of its goal", safety_active: [right_q4, right_q2]}
dt_s: 0.005
duration_s: 25.0
cell:
  object_origin_m: [0.5, 0.0, 0.59]
  object_length_m: 0.10
  grasp_tilt_deg: 30.0
  object_goal_m: [1.05, 0.2, 0.35]
  joint_limits:
    gain_1_s: 0.25
  min_altitude:
    gain_1_s: 0.5
  # The left arm passes close to a singular configuration on the way: at the default 0.2 m/s
  # its joints accelerate up to 3.7 rad/s^2 (0.019 rad/s per step); 0.12 m/s keeps every
  # step's command change within 0.01 rad/s.
  object_pose:
    max_linear_m_s: 0.12
