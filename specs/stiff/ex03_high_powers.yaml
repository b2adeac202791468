# Case 4 of the stiff/extreme study: Example 3 with high powers.
# What it tests: Example 3 (Eqs. 42-45), phi = x1**p/p + x1 - x2**s/s - x2**r/r, with
#   p = 11 (odd), s = 6, r = 8, on an orbit that reaches |x2| = 2.34, where the terms
#   x2**8/8 ~ 110 and x1**11/11 ~ 140 and the gradient |A| ~ 1e3 vary over four orders
#   of magnitude along the orbit (A = [x1**10 + 1, -(x2**5 + x2**7)]).
# Parameters: p = 11, s = 6, r = 8 (structural exponents, fixed before differentiation),
#   k1 = 1, k2 = +1 (chosen: with Example 1's k2 = -1 and p > r the orbit is unbounded,
#   x2 ~ 3e4 at t = 20 for p = 9, because V = (x1**2 - x2**2)/2 -> -inf along the curve;
#   see README), x2(0) = c2 = 0.5, x2_dot(0) = c4 = 3 (chosen, energetic enough to visit
#   |x| > 1); x1(0) and x1_dot(0) are solved from the constraint (odd p: unique x1).
#   Conservative and autonomous: the potential defines the invariant `energy`.
# Expected behaviour: every method reaches t_end with energy drift <= 6e-7 and residuals
#   <= 2e-6 (standard, LSODA worst); DOP853 (rtol 1e-12) and Radau (rtol 1e-10) agree
#   to ~1e-8. Use --set p=10 --set r=8 for an even p (x1 then has two branches; the
#   guess x1 = 0 keeps the one through the origin).
cdyn: 1
name: ex03_high_powers
description: "Example 3 with p = 11, s = 6, r = 8 and k2 = +1, on an orbit reaching |x| ~ 2.3"
coordinates: [x1, x2]
parameters:
  k1: 1
  k2: 1          # chosen: bounded orbit (see header)
  p: 11          # exponent, odd
  s: 6           # exponent, even
  r: 8           # exponent, even
  c2: 0.5        # x2(0)
  c4: 3          # x2_dot(0)
potential: "(k1*x1**2 + k2*x2**2)/2"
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
  rtol: 1e-11
  atol: 1e-13
output:
  samples: 2001
