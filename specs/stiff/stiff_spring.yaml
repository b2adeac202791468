# Case 1 of the stiff/extreme study: a stiff spring on Example 1.
# What it tests: Example 1 of Udwadia & Bulatovic (x1, x2 on the moving parabola
#   phi = x1 - x2**2/2 - g*sin(t), k1 = 1, k2 = -1, g = 1) plus a third unit mass x3
#   tied to x2 by a spring of stiffness K = 1e6 (1e6 times the slow mode's unit
#   stiffness) and a dashpot c = 1e3 across the same pair.
# Parameters: k1 = 1, k2 = -1, g = 1 (paper), K = 1e6, c = 1e3 (chosen), x2(0) = x3(0) = 0.5,
#   x2_dot(0) = x3_dot(0) = 0.5 (paper's c2, c4 for x2; x3 starts with x2); x1, x1_dot
#   are solved from the constraint (Eq. 14: x1 = 0.125, x1_dot = 1.25).
# Expected behaviour: the relative mode x2 - x3 has eigenvalues near -c/m +- i*sqrt(2K - c^2),
#   i.e. ~ -900 +- 1000i (measured max|Re| = 900 at t = 0), against slow modes of
#   order 1, so the problem is stiff in the classical sense (fast, damped, only resolved
#   for stability). `method: auto` picks Radau. DOP853 and RK45 are flagged
#   stiff_bound (their steps sit at the stability boundary, h*rho(J) ~ 6 resp. 3.3)
#   and take ~19x (DOP853) resp. ~37x (RK45) as many steps as Radau at rtol 1e-6.
#   Without the dashpot (--set c=0) the fast mode is an undamped 1414 rad/s
#   oscillation; auto judges by max|lambda| and picks Radau (README, finding F1; it
#   looked at max|Re lambda| only and picked a DOP853 run that came out stiff-bound).
cdyn: 1
name: stiff_spring
description: "Example 1 plus a third mass tied to x2 by a stiff spring (K = 1e6) and dashpot (c = 1e3)"
coordinates: [x1, x2, x3]
parameters:
  k1: 1
  k2: -1
  g: 1
  K: 1e6         # stiff spring x2 -- x3 (chosen)
  c: 1e3         # dashpot x2 -- x3 (chosen; damping ratio ~0.7 for the relative mode)
  c2: 0.5
  c4: 0.5
forces:
  - "-k1*x1"
  - "-k2*x2 - K*(x2 - x3) - c*(x2_dot - x3_dot)"
  - "-K*(x3 - x2) - c*(x3_dot - x2_dot)"
constraints:
  holonomic:
    - "x1 - x2**2/2 - g*sin(t)"          # Eq. (12)
initial:
  q: {x2: c2, x3: c2}
  q_dot: {x2: c4, x3: c4}
simulate:
  t_end: 20
  method: auto
  rtol: 1e-6
  atol: 1e-9
output:
  samples: 201
