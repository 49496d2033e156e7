model HumanOperator
  "Leader's hand trajectory in the world frame: stand, forward, sideways, turn, backward, stand"

  // The hand moves in its heading frame (forward = along the current yaw,
  // left = +90 deg from it) through six non-overlapping segments.  Inside
  // each moving segment of duration D the speed ramps up over the first
  // `ramp` seconds and down over the last `ramp` seconds with the smoothstep
  // s(u) = 3u^2 - 2u^3, so the velocity is continuously differentiable in
  // time and the segment covers exactly speed * (D - ramp) (each ramp
  // contributes half its duration).  ramp must not exceed half of the
  // shortest moving segment.  Defaults: a 19 s walk, 1 s standing, 4 s
  // forward at 0.1 m/s, 4 s to the left at 0.05 m/s, 4 s turning left at
  // 0.15 rad/s, 4 s backward at 0.05 m/s, 2 s standing; the hand starts
  // where a human holds Talos' right hand, in front of the robot at waist
  // height.

  parameter Real T_stand_begin(unit = "s", min = 0) = 1
    "Duration of the first standing segment";
  parameter Real T_forward(unit = "s", min = 0) = 4
    "Duration of the forward segment";
  parameter Real T_sideways(unit = "s", min = 0) = 4
    "Duration of the sideways segment";
  parameter Real T_turn(unit = "s", min = 0) = 4
    "Duration of the turning segment";
  parameter Real T_backward(unit = "s", min = 0) = 4
    "Duration of the backward segment";
  parameter Real T_stand_end(unit = "s", min = 0) = 2
    "Duration of the last standing segment";
  parameter Real v_forward(unit = "m/s") = 0.1
    "Forward speed along the hand's heading";
  parameter Real v_sideways(unit = "m/s") = 0.05
    "Sideways speed across the hand's heading, + = to the left";
  parameter Real turn_rate(unit = "rad/s") = 0.15
    "Yaw rate of the turning segment, + = counter-clockwise seen from above";
  parameter Real v_backward(unit = "m/s") = 0.05
    "Backward speed, + = against the hand's heading";
  parameter Real ramp(unit = "s", min = 1e-3) = 0.5
    "Duration of the speed ramps at both ends of each moving segment";
  parameter Real x0(unit = "m") = 0.4 "Initial hand position x, world frame";
  parameter Real y0(unit = "m") = -0.25 "Initial hand position y, world frame";
  parameter Real z0(unit = "m") = 1.0 "Hand height, world frame";
  parameter Real yaw0(unit = "rad") = 0 "Initial hand heading about z, world frame";

  output Real hand_pose[7]
    "Hand pose, world frame: position (m) then unit quaternion scalar-first (w, x, y, z)";
  output Real hand_twist[6]
    "Hand twist, world frame: linear velocity (m/s) then angular velocity (rad/s)";

  Real px(start = x0, unit = "m") "Hand position x, world frame";
  Real py(start = y0, unit = "m") "Hand position y, world frame";
  Real yaw(start = yaw0, unit = "rad") "Hand heading about z, world frame";

protected
  final parameter Real t_begin[4] = {
    T_stand_begin,
    T_stand_begin + T_forward,
    T_stand_begin + T_forward + T_sideways,
    T_stand_begin + T_forward + T_sideways + T_turn}
    "Start times of the forward, sideways, turning and backward segments (s)";
  final parameter Real duration[4] = {T_forward, T_sideways, T_turn, T_backward}
    "Durations of the moving segments (s)";
  Real rise[4] "Progress through each segment's ramp-up, clipped to 0..1";
  Real fall[4] "Progress back through each segment's ramp-down, clipped to 0..1";
  Real profile[4] "Speed profile of each moving segment, 0..1";
  Real v_heading[2](each unit = "m/s")
    "Hand velocity in its heading frame: forward, left";

equation
  for k in 1:4 loop
    rise[k] = min(max((time - t_begin[k]) / ramp, 0), 1);
    fall[k] = min(max((t_begin[k] + duration[k] - time) / ramp, 0), 1);
    profile[k] = rise[k]^2 * (3 - 2 * rise[k]) * fall[k]^2 * (3 - 2 * fall[k]);
  end for;
  v_heading = {v_forward * profile[1] - v_backward * profile[4], v_sideways * profile[2]};
  der(px) = cos(yaw) * v_heading[1] - sin(yaw) * v_heading[2];
  der(py) = sin(yaw) * v_heading[1] + cos(yaw) * v_heading[2];
  der(yaw) = turn_rate * profile[3];
  hand_pose = {px, py, z0, cos(yaw / 2), 0, 0, sin(yaw / 2)};
  hand_twist = {der(px), der(py), 0, 0, 0, der(yaw)};
end HumanOperator;
