# Heavy symmetric top with a fixed point, in Euler angles: th (nutation, from the upward
# vertical), ph (precession), ps (spin). I1 about the axes through the fixed point normal
# to the symmetry axis, I3 about it; the centre of mass at distance l on the axis.
#   T = I1 (th_dot**2 + sin(th)**2 ph_dot**2)/2 + I3 (ps_dot + cos(th) ph_dot)**2/2
# is purely quadratic in the velocities (T = T2) but not diagonal: the derived velocity
# forces carry the gyroscopic coupling. M is singular at th = 0 (Euler angles degenerate);
# the initial data keep th in about [0.8, 1.1].
# Conserved: the energy T + V (found by cdyn) and the momenta p_ph, p_ps (given as
# invariants). The nutation bounds are the roots of the cubic in u = cos(th)
# (tests/model/test_lagrangian.py).
cdyn: 1
name: heavy_top_euler
description: heavy symmetric top in Euler angles (kinetic_energy with gyroscopic terms)
coordinates: [th, ph, ps]
parameters:
  I1: 1
  I3: 0.4
  m: 1
  g: 9.81
  l: 0.3
kinetic_energy: I1*(th_dot**2 + sin(th)**2*ph_dot**2)/2 + I3*(ps_dot + cos(th)*ph_dot)**2/2
potential: m*g*l*cos(th)
invariants:
  p_ph: I1*sin(th)**2*ph_dot + I3*cos(th)*(ps_dot + cos(th)*ph_dot)
  p_ps: I3*(ps_dot + cos(th)*ph_dot)
initial:
  q: {th: 0.8, ph: 0, ps: 0}
  q_dot: {th: 0, ph: 1, ps: 12}
simulate:
  t_end: 10
  rtol: 1e-12
  atol: 1e-14
output:
  samples: 4001
