# A pendulum with viscous damping c and a torsion spring k at its pivot (angle theta).
name: damped_pendulum
coordinates: [theta]
parameters:
  g: 9.81
  l: 1
  c: 0.5              # the guesses a fit starts from
  k: 2
mass: [1]
forces: [-(g/l)*sin(theta) - c*theta_dot - k*theta]
initial:
  q: {theta: 1}
  q_dot: {theta: 0}
simulate:
  t_end: 6
  rtol: 1.0e-10
  atol: 1.0e-12
output:
  samples: 121
