# A thin disk rolling upright without slipping on the plane (nonholonomic).
name: rolling_disk
coordinates: [x, y, theta, phi]   # contact point, heading, rolling angle
parameters:
  m: 1
  R: 0.5
  I_turn: m*R**2/4                # about the vertical diameter
  I_roll: m*R**2/2                # about the axle
  w: 1                            # heading rate theta_dot(0)
  W: 2                            # rolling rate phi_dot(0)
mass: [m, m, I_turn, I_roll]
constraints:
  nonholonomic:                   # the contact point does not slip
    - x_dot - R*cos(theta)*phi_dot
    - y_dot - R*sin(theta)*phi_dot
invariants:
  T: (m*(x_dot**2 + y_dot**2) + I_turn*theta_dot**2 + I_roll*phi_dot**2)/2
initial:
  q: {x: 0, y: 0, theta: 0, phi: 0}
  q_dot: {theta: w, phi: W}       # x_dot and y_dot are solved from the constraints
simulate:
  t_end: 6.283185307179586        # one turn: 2*pi/w
output:
  samples: 101
