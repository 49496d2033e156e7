model WristCoupling "Spring-damper between the leader's hand and the follower's hand: the wrench the follower feels"
  parameter Real K[3](each unit = "N/m", each min = 0) = {300, 300, 300} "translational stiffness per world axis";
  parameter Real D[3](each unit = "N.s/m", each min = 0) = {30, 30, 30} "translational damping per world axis";
  parameter Real rest[3](each unit = "m") = {0.4, -0.25, 1.0} "follower hand position at zero displacement, world frame";
  input Real leader_pose[7] "leader hand pose, world frame: position (m) then unit quaternion (w, x, y, z)";
  input Real leader_twist[6] "leader hand twist, world frame: linear (m/s) then angular (rad/s)";
  input Real follower_displacement[6] "follower hand displacement from rest, world frame: m then rad";
  input Real follower_velocity[6] "follower hand velocity, world frame: m/s then rad/s";
  output Real wrench[6] "wrench on the follower hand, world frame: force (N) then torque (N.m)";
equation
  for i in 1:3 loop
    wrench[i] = K[i] * (leader_pose[i] - rest[i] - follower_displacement[i]) + D[i] * (leader_twist[i] - follower_velocity[i]);
    wrench[i + 3] = 0;
  end for;
end WristCoupling;
