# Figures 1 and 2 (benchmark) of Udwadia & Bulatovic: the "reduced" equation (24) of
# Example 1, integrated as an unconstrained 1-DOF system in q2 = x2.
#   (1 + q2**2) q2'' + q2 q2'**2 + k2 q2 + k1 q2 (q2**2/2 + g sin t) - g q2 sin t = 0
# Parameters and integrator settings as in the text before Fig. 1: k1 = 1, k2 = -1,
# g = 1, q2(0) = c2 = 0.5, q2_dot(0) = c4 = 0.5, order 8-9 RK (DOP853), rtol 2.5e-13,
# atol 1e-14. Fig. 1(a) shows q2 on [1970, 1990] s, Fig. 1(b) the phase portrait.
# The paper takes this solution as "accurate" and uses x1~ = q2**2/2 + g sin t (Eq. 22)
# as the benchmark of Fig. 2(a) and 2(d); the figure code forms x1~ from this run.
# Sampled like specs/paper/ex01 (every 0.05 s) so that Fig. 2 compares equal times.
cdyn: 1
name: fig01_ex01_reduced
description: "Example 1, reduced equation (24) in q2 = x2 (Fig. 1; benchmark of Fig. 2)"
coordinates: [x2]
parameters:
  k1: 1
  k2: -1
  g: 1
  c2: 0.5        # q2(0) = x2(0)
  c4: 0.5        # q2_dot(0)
forces:
  - "-(x2*x2_dot**2 + k2*x2 + k1*x2*(x2**2/2 + g*sin(t)) - g*x2*sin(t))/(1 + x2**2)"
initial:
  q: {x2: c2}
  q_dot: {x2: c4}
simulate:
  t_start: 0
  t_end: 2000
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  every: 0.05
