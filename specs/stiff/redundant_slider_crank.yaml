# A dependent set that is dependent everywhere: a driven slider-crank with its rod length
#   stated once more.
# What it tests: crank angle th (driven: th = w t), rod angle ph, slider position x on the
#   x axis; the rod's end lies on the axis (r sin th = L sin ph) at x = r cos th + L cos ph.
#   The rod length measured from the crank pin, (x - r cos th)**2 + (r sin th)**2 = L**2,
#   follows from those two: four rows of A in n = 3 coordinates, rank 3 < m = 4 on and off
#   the manifold (as in redundant_duplicate). No degree of freedom is left: the motion is
#   the kinematics, whatever the forces.
# Closed form: th = w t, ph = asin(r sin(w t) / L), x = r cos(w t) + L cos(ph).
# Parameters: r = 0.5, L = 1.5, w = 2 pi (one turn per second), inertias J1, J2, slider
#   mass ms and a spring k on the slider (they set the constraint forces only).
# Expected behaviour: the closed form on either backend (compiled: csrc/uk_rank.c).
cdyn: 1
name: redundant_slider_crank
description: "driven slider-crank with the rod length stated twice (rank 3 of m = 4, n = 3)"
coordinates: [th, ph, x]
parameters:
  r: 0.5
  L: 1.5
  w: 2*pi
  J1: 0.1
  J2: 0.2
  ms: 1
  k: 10
mass: [J1, J2, ms]
forces: {x: -k*x}
constraints:
  holonomic:
    - r*sin(th) - L*sin(ph)                                 # rod end on the axis
    - x - r*cos(th) - L*cos(ph)                             # slider at the rod end
    - th - w*t                                              # the drive
    - (x - r*cos(th))**2 + (r*sin(th))**2 - L**2            # rod length (implied)
initial:
  q: {th: 0, ph: 0, x: r + L}
  q_dot: {th: w, ph: r*w/L, x: 0}
simulate: {t_end: 10, method: DOP853, rtol: 1e-10, atol: 1e-12, max_wall_time: 120}
output: {samples: 1001}
