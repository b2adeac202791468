# A spatial double pendulum of two uniform rods (length L, mass m, radius a), joined by
# spherical joints: rod1 hangs from the fixed point at the origin (its position `fixed`:
# a spherical joint to the world), rod2 from the lower end of rod1 (a joint). Each rod's
# body frame has its origin at its upper end and its axis along -z; the centre of mass
# halfway down. The rods' spin about their own axes stays constant (the joints act on
# the axes), here zero (rod1 starts turning about an axis normal to it, at the rate
# spin1, swinging its tip out of its initial plane); their motion is then that of two
# thin rods swinging in 3-D (tests/bodies/test_double_pendulum.py: against two spherical
# pendulum angles per rod, derived and integrated in the test).
cdyn: 1
name: double_pendulum_3d
description: spatial double pendulum of two rods with spherical joints
parameters:
  m: 1
  L: 1
  a: 0.05
  g: 9.81
  tilt1: 0.6
  tilt2: 1.0
  spin1: 1.5
bodies:
  rod1:
    mass: m
    inertia: [m*L**2/12 + m*a**2/4, m*L**2/12 + m*a**2/4, m*a**2/2]
    centre_of_mass: [0, 0, -L/2]
    draw: {box: [2*a, 2*a, L]}   # cdyn animate: the rod about its centre of mass
    position: fixed
    points: {tip: [0, 0, -L]}
    initial:
      orientation: {axis: [1, 0, 0], angle: tilt1}
      omega: [0, spin1*cos(tilt1), spin1*sin(tilt1)]
  rod2:
    mass: m
    inertia: [m*L**2/12 + m*a**2/4, m*L**2/12 + m*a**2/4, m*a**2/2]
    centre_of_mass: [0, 0, -L/2]
    draw: {box: [2*a, 2*a, L]}   # cdyn animate: the rod about its centre of mass
    position: free
    initial:
      orientation: {axis: [0, 1, 0], angle: tilt2}
      position: [0, L*sin(tilt1), -L*cos(tilt1)]
      velocity: [-spin1*L, 0, 0]
joints:
  - {type: spherical, body: rod2, at: [0, 0, 0], to: rod1, to_at: [0, 0, -L]}
potential: m*g*(rod1_cz + rod2_cz)
simulate:
  t_end: 5
  rtol: 1e-11
  atol: 1e-13
output:
  samples: 501
