# A bead of mass m on a hoop of radius R spinning at the constant rate omega about its
# vertical diameter; theta is measured from the bottom. In the hoop's frame
#   T = m*R**2*(theta_dot**2 + Omega2*sin(theta)**2)/2,   Omega2 = omega**2,
#   V = -m*g*R*cos(theta),
# so T0 = m*R**2*Omega2*sin(theta)**2/2 and the amended potential is
#   W = V - T0 = -m*g*R*cos(theta) - m*R**2*Omega2*sin(theta)**2/2.
# W'(theta) = m*R*sin(theta)*(g - R*Omega2*cos(theta)): equilibria theta = 0, pi and,
#   for Omega2 > g/R, cos(theta) = g/(R*Omega2) (the side equilibria).
# W''(0) = m*R*(g - R*Omega2): the bottom is stable for Omega2 < g/R, unstable above;
#   at Omega2 = g/R, W = const + m*g*R*theta**4/8 + ...: a degenerate strict minimum.
# W'' at the side equilibria = m*R**2*Omega2*sin(theta)**2 > 0: stable.
# V alone would call the bottom stable for every Omega2, which is wrong above g/R.
cdyn: 1
name: spinning_hoop
description: "Bead on a hoop spinning about its vertical diameter (rotating frame, T0 term): stability by the amended potential V - T0"
coordinates: [theta]
parameters:
  m: 1
  g: 9.81
  R: 1
  Omega2: 4      # omega**2; below g/R = 9.81 the bottom is stable
  theta0: 0.3
kinetic_energy: "m*R**2*(theta_dot**2 + Omega2*sin(theta)**2)/2"
potential: "-m*g*R*cos(theta)"
initial:
  q: {theta: theta0}
  q_dot: {theta: 0}
simulate:
  t_end: 10
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
equilibria:
  bounds: {theta: [-3.5, 3.5]}
