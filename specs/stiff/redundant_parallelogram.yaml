# A dependent set in a mechanism: a parallelogram linkage with a third, implied crank.
# What it tests: two cranks of length l pivoted at (0, 0) and (d, 0) carry point masses at
#   their tips (x1, y1) and (x2, y2), joined by a coupler of length d; a third crank of
#   length l pivoted at (d/2, 0) holds the coupler's midpoint. On the parallelogram branch
#   the third crank's constraint is implied by the other three: its gradient is the sum of
#   the two cranks' (rows of A: [x1, y1, 0, 0], [0, 0, x2 - d, y2], [-d, 0, d, 0] and
#   [x1, y1, x1, y1], halved), so rank A = 3 < m = 4 on the manifold and the drift breaks
#   the dependency off it (as in redundant_dependent_ex06b).
# Closed form: x1 = l cos(th), y1 = l sin(th), x2 = d + x1, y2 = y1 with the pendulum
#   th'' = -(g/l) cos(th): T = (m1 + m2) l**2 th_dot**2 / 2, V = (m1 + m2) g l sin(th).
#   From th(0) = th0 at rest it swings between th0 and -pi - th0, away from the collinear
#   positions th = 0, pi where rank A drops to 2 (--set w0=8 reaches th = 0: a rank loss).
# Parameters: l = 1, d = 2, m1 = 1, m2 = 2, g = 9.81, th0 = -0.5 (w0 = 0).
# Expected behaviour: the closed-form motion on either backend (the compiled one solves
#   at the rank 3 found at the start, csrc/uk_rank.c); with w0 = 8 both stop near th = 0
#   with the rank-loss diagnosis.
cdyn: 1
name: redundant_parallelogram
description: "parallelogram linkage with an implied third crank (rank 3 of m = 4 on the manifold)"
coordinates: [x1, y1, x2, y2]
parameters:
  l: 1
  d: 2
  m1: 1
  m2: 2
  g: 9.81
  th0: -0.5
  w0: 0
mass: [m1, m1, m2, m2]
potential: m1*g*y1 + m2*g*y2
constraints:
  holonomic:
    - x1**2 + y1**2 - l**2                                  # left crank
    - (x2 - d)**2 + y2**2 - l**2                            # right crank
    - (x2 - x1)**2 + (y2 - y1)**2 - d**2                    # coupler
    - ((x1 + x2)/2 - d/2)**2 + ((y1 + y2)/2)**2 - l**2      # middle crank (implied)
initial:
  q: {x1: l*cos(th0), y1: l*sin(th0), x2: d + l*cos(th0), y2: l*sin(th0)}
  q_dot: {x1: -l*sin(th0)*w0, y1: l*cos(th0)*w0, x2: -l*sin(th0)*w0, y2: l*cos(th0)*w0}
simulate: {t_end: 10, method: DOP853, rtol: 1e-10, atol: 1e-12, max_wall_time: 120}
output: {samples: 1001}
