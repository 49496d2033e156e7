model Admittance
  "6D admittance of the contact point: M r'' + B r' = f per axis (eq. 11, paper 000)"

  // Defaults: the same time constant M/B = 0.1 s on every axis.  That is
  // well above the 5 ms control period (20 steps per time constant, so a
  // fixed-step integrator is comfortably stable and accurate) and well below
  // the period of a human's guiding motion (about 1 s), so the hand follows
  // the operator without lag he would feel.  The damping sets the steady
  // compliance: a 10 N pull moves the hand at 10/80 = 0.125 m/s, about the
  // walking speed a human leads with; a 1 N.m twist turns it at 0.1 rad/s.
  parameter Real M[6](each min = 1e-6) = {8, 8, 8, 1, 1, 1}
    "Virtual inertia per axis: kg for the translations x, y, z, then kg.m2 for the rotations about x, y, z";
  parameter Real B[6](each min = 0) = {80, 80, 80, 10, 10, 10}
    "Virtual damping per axis: N.s/m for the translations, then N.m.s/rad for the rotations";

  input Real wrench[6]
    "Wrench f on the contact point, world frame: force (N) then torque (N.m)";
  output Real displacement[6](each start = 0)
    "Displacement r of the contact point from its rest pose, world frame: translation (m) then rotation (rad) about x, y, z";
  output Real velocity[6](each start = 0)
    "Velocity of the contact point, world frame: linear (m/s) then angular (rad/s)";

equation
  for i in 1:6 loop
    der(displacement[i]) = velocity[i];
    M[i] * der(velocity[i]) + B[i] * velocity[i] = wrench[i];  // eq. 11, paper 000
  end for;
end Admittance;
