# Udwadia & Bulatovic, Example 2: Eqs. (32)-(39) (explicit equation of motion
# Eq. 35, initial data Eqs. 38-39). No figure.
# Parameters: the paper gives no values for this example. Chosen here:
#   k1 = 1, k2 = 1 and g = 0.2. (With Example 1's k2 = -1 the motion runs off
#   to infinity along the asymptotes x2 + 1 = +-sqrt(2)*(x1 + 1/2), where the
#   potential (k1*x1**2 + k2*x2**2)/2 ~ (k1 + 2*k2)*x1**2/2 is unbounded below;
#   k1 + 2*k2 > 0 keeps the orbit bounded.) g = 0.2 satisfies |g| < 1/4, so
#   that, as stated after Eq. (41), no trajectory can pass through the singular
#   point (-1/2, -1) of Eq. (35); the orbit stays on the x2 > -1 branch.
# Initial data: c1 = x1(0) = 0.5 and c3 = x1_dot(0) = 0.5 are given; x2(0) and
#   x2_dot(0) are solved from the constraint. The + root of Eq. (38) is chosen:
#   x2(0) = -1 + sqrt(1 + 2*c1**2 + 2*c1) = -1 + sqrt(2.5) = 0.58114; the guess
#   below selects it (the - root is -2.58114). Eq. (39) then gives
#   x2_dot(0) = (c3*(2*c1 + 1) - g)/sqrt(2.5) = 0.50596.
# Checked: Eq. (5) with this spec reproduces Eq. (35) exactly (scratch sympy).
# No corrections needed.
cdyn: 1
name: ex02
description: "Example 2, Eqs. (32)-(39): the Example 1 system on the moving hyperbola x1**2 + x1 - x2**2/2 - x2 = g*sin(t); no single global reduced coordinate"
coordinates: [x1, x2]
parameters:
  k1: 1          # chosen
  k2: 1          # chosen (k1 + 2*k2 > 0: bounded motion)
  g: 0.2         # chosen, |g| < 1/4
  c1: 0.5        # x1(0)
  c3: 0.5        # x1_dot(0)
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic:
    - "x1**2 + x1 - x2**2/2 - x2 - g*sin(t)"      # Eq. (32)
initial:
  q: {x1: c1}
  q_dot: {x1: c3}
  guess: {x2: 0.6}                                  # + root of Eq. (38)
simulate:
  t_end: 20
  method: DOP853
  rtol: 2.5e-13
  atol: 1e-14
output:
  samples: 2001
