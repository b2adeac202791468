# A bead on a circular hoop of radius R spinning at a constant rate w about its vertical
# diameter, written in the frame of the hoop: th is the angle from the bottom.
#   T = m R**2 (th_dot**2 + w**2 sin(th)**2)/2 = T2 + T0 (T0: the frame's rotation; no
#   explicit t), V = -m g R cos(th), light Rayleigh damping D = c R**2 th_dot**2/2.
# The bottom th = 0 is stable for w**2 < g/R and loses its stability at w**2 = g/R, where
# two side equilibria cos(th) = g/(R w**2) appear (a pitchfork). With the damping the
# verdicts follow from the linearisation:
#   cdyn equilibria specs/lagrangian/bead_on_spinning_hoop.yaml --set w=2   (below: 3.132)
#   cdyn equilibria specs/lagrangian/bead_on_spinning_hoop.yaml --set w=4   (above)
# Without damping (--set c=0) cdyn records the Jacobi integral h = T2 - T0 + V.
cdyn: 1
name: bead_on_spinning_hoop
description: bead on a hoop spinning at w, in the rotating frame, lightly damped
coordinates: [th]
parameters:
  m: 1
  R: 1
  g: 9.81
  w: 4
  c: 0.05
kinetic_energy: m*R**2*(th_dot**2 + w**2*sin(th)**2)/2
potential: -m*g*R*cos(th)
dissipation: c*R**2*th_dot**2/2
initial:
  q: {th: 0.1}
  q_dot: {th: 0}
simulate:
  t_end: 20
equilibria:
  bounds: {th: [-3, 3]}
