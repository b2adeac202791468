# A planar double pendulum in Cartesian coordinates: two point masses on rigid rods.
name: double_pendulum
coordinates: [x1, y1, x2, y2]
parameters:
  m1: 1
  m2: 1
  l1: 1
  l2: 1
  g: 9.81
  theta1: pi/2          # starting angles from the downward vertical
  theta2: pi/2
mass: [m1, m1, m2, m2]
potential: m1*g*y1 + m2*g*y2
constraints:
  holonomic:
    - x1**2 + y1**2 - l1**2
    - (x2 - x1)**2 + (y2 - y1)**2 - l2**2
initial:
  q: {x1: l1*sin(theta1), y1: -l1*cos(theta1),
      x2: l1*sin(theta1) + l2*sin(theta2), y2: -l1*cos(theta1) - l2*cos(theta2)}
  q_dot: {x1: 0, y1: 0, x2: 0, y2: 0}
simulate:
  t_end: 2
output:
  samples: 201
