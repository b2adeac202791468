# Heavy symmetric top with a fixed point, as a rigid body with a unit quaternion (no
# singular chart: it may start upright, th0 = 0). The same top and the same start as
# specs/lagrangian/heavy_top_euler.yaml: I1 about the axes through the fixed point normal
# to the symmetry axis, I3 about it, the centre of mass at distance l on the axis; the
# body's inertia is about its centre of mass, so I1 - m l^2 (the parallel-axis theorem).
# Initial data: the tilt th0 of the symmetry axis from the upward vertical and the Euler
# angle rates ph_dot0 (precession), ps_dot0 (spin) of that spec, ph = ps = 0.
# Conserved: the energy (found by cdyn), p_ph = L_z (angular momentum about the fixed
# point, vertical) and p_ps = L_3 (about the symmetry axis).
cdyn: 1
name: heavy_top
description: heavy symmetric top with a fixed point, orientation as a unit quaternion
parameters:
  I1: 1
  I3: 0.4
  m: 1
  g: 9.81
  l: 0.3
  th0: 0.8
  ph_dot0: 1
  ps_dot0: 12
bodies:
  top:
    mass: m
    inertia: [I1 - m*l**2, I1 - m*l**2, I3]
    centre_of_mass: [0, 0, l]
    position: fixed
    # drawn as a disk with the top's I3 = m r^2 / 2 about its axis (cdyn animate)
    draw: {disk: {radius: sqrt(2*I3/m), thickness: 0.05}}
    initial:
      orientation: {euler: [0, th0, 0]}
      euler_rates: [ph_dot0, 0, ps_dot0]
potential: m*g*top_cz
invariants:
  p_ph: top_Lz
  p_ps: top_L3
simulate:
  t_end: 10
  rtol: 1e-12
  atol: 1e-14
output:
  samples: 4001
