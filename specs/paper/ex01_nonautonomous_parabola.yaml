# Udwadia & Bulatovic, Example 1: Eqs. (11)-(18) (explicit equation of motion),
# Eq. (24) (reduced equation), Figs. 1 and 2.
# Values are those of the paper's computation (text before Fig. 1):
#   k1 = 1, k2 = -1, g = 1, c2 = c4 = 0.5, i.e. x2(0) = c2, x2_dot(0) = c4;
#   x1(0) = c2**2/2 and x1_dot(0) = g + c2*c4 (Eq. 14) are left to be solved
#   from the constraint. Fig. 1(a) shows the window [1970, 1990] s; the run goes
#   to 2000 s. Integrator settings as stated in the paper for all computations
#   (MATLAB order 8-9 RK, rtol 2.5e-13, atol 1e-14).
# Checked: Eq. (5) with this spec reproduces Eq. (18) exactly (scratch sympy).
# No corrections needed.
cdyn: 1
name: ex01
description: "Example 1, Eqs. (11)-(18), (24), Figs. 1-2: 2-DOF linear system on the moving parabola x1 = x2**2/2 + g*sin(t); stays 2-DOF, constraint drift in (x1, x2) coordinates"
coordinates: [x1, x2]
parameters:
  k1: 1
  k2: -1
  g: 1
  c2: 0.5        # x2(0)
  c4: 0.5        # x2_dot(0)
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic:
    - "x1 - x2**2/2 - g*sin(t)"          # Eq. (12)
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
