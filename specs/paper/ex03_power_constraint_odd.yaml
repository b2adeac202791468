# Udwadia & Bulatovic, Example 3: Eqs. (42)-(45) (explicit equation of motion
# Eq. 45), case p odd (Eq. 48 discusses p odd, Eq. 49-50 p even). No figure.
# Naming: the paper's integers p, s, r of Eq. (42) are the exponents here (the
#   parameters p, s, r below); they are not initial-data constants in this
#   example. Initial data use the paper's letters c2, c4 instead.
# Parameters: the paper gives no values. Chosen to satisfy its assumptions
#   (p odd >= 6, s and r even, p != r != s, all >= 6): p = 7, s = 6, r = 8;
#   k1 = 1, k2 = -1 as in Example 1 ("the unconstrained 2-DOF system of Eq. 11").
# Initial data (text after Eq. 45): c2 = x2(0) and c4 = x2_dot(0) are chosen
#   freely (0.5, 0.5); x1(0) and x1_dot(0) are solved from Eqs. (43)-(44).
#   For odd p, x1 is unique (x1(0) ~ 0.00309); the guess only helps the solver.
# Checked: Eq. (5) with this spec reproduces Eq. (45) exactly (scratch sympy).
# No corrections needed.
cdyn: 1
name: ex03_odd
description: "Example 3, Eqs. (42)-(45), p odd: Example 1 system on x1**p/p + x1 = x2**s/s + x2**r/r; no reduced equation obtainable in closed form"
coordinates: [x1, x2]
parameters:
  k1: 1          # chosen (Example 1 value)
  k2: -1         # chosen (Example 1 value)
  p: 7          # exponent, chosen: odd, >= 6
  s: 6          # exponent, chosen: even, >= 6
  r: 8          # exponent, chosen: even, >= 6, p != r != s
  c2: 0.5        # x2(0), chosen
  c4: 0.5        # x2_dot(0), chosen
potential: "(k1*x1**2 + k2*x2**2)/2"    # Eq. (29): Q = -[k1*x1, k2*x2]; conservative, autonomous
constraints:
  holonomic:
    - "x1**p/p + x1 - x2**s/s - x2**r/r"          # Eq. (43)
initial:
  q: {x2: c2}
  q_dot: {x2: c4}
  guess: {x1: 0}
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
