# Case 9 of the stiff/extreme study: scale of values (the Hairer-Wanner car axis problem).
# What it tests: the car axis problem of the IVP Test Set (Mazzia & Magherini, "caraxis";
#   Hairer & Wanner, Solving ODEs II): a left wheel (xl, yl) and a right wheel (xr, yr),
#   each of small mass k = Mb*eps**2/2 = 5e-4 on a unit spring to its anchor, joined by an
#   axis of length L, the left one constrained to the line through the origin normal to
#   the moving anchor direction (xb, yb) (yb = r*sin(w*t)). Index-3 DAE in the test set;
#   here the same ideal constraints through Eq. (5), with mass: [k, k, k, k].
#   Scales: positions s*(0.05..1), masses mu*5e-4, spring forces mu*O(1), frequencies
#   sqrt(1/5e-4) = 45 rad/s and w = 10 rad/s.
# Scaling parameters: s (length unit) and mu (mass/force unit): in units where lengths are
#   multiplied by s and masses by mu, x_s(t) = s*x(t) exactly, so --set s=1e8 --set mu=1e-8
#   (lengths 1e8, masses 5e-12) must give the same motion once atol is scaled by s
#   (atol = 1e-12*s). The test set's reference at t = 3 (GAMD in quad precision) is used.
# Parameters: eps = 1e-2, Mb = 10, L = 1, L0 = 1/2, r = 0.1, w = 10, g = 1 (test set).
# Initial data (test set, consistent): xl = 0, yl = L0, xr = L, yr = L0,
#   xl_dot = xr_dot = -L0/L, yl_dot = yr_dot = 0 (in units of s).
# Expected behaviour: DOP853 (431 steps) and RK45 match the reference at t = 3 to 1e-11
#   (positions) / 1e-9 (velocities), relative to s, for s = 1 and for
#   (s, mu, atol) = (1e8, 1e-8, 1e-4) and (1e-8, 1e8, 1e-20) with identical step counts;
#   with an unscaled atol = 1e-12 at s = 1e-8 the run is "ok" but wrong by 1e-5
#   relative; the result's notes say that atol, not rtol, controls those components
#   (finding F6). Radau/BDF/LSODA also match (Radau 1.6e-13); their Jacobian is now
#   assembled from derivatives of M, Q, A, b (it took ~105 s of sympy before; F7).
cdyn: 1
name: car_axis_scaled
description: "Car axis problem (IVP Test Set) through Eq. (5), with length/mass unit parameters s, mu"
coordinates: [xl, yl, xr, yr]
parameters:
  eps: 1e-2
  Mb: 10
  k: Mb*eps**2/2     # wheel mass, 5e-4
  g: 1
  w: 10
  s: 1               # length unit (positions and velocities scale with s)
  mu: 1              # mass unit (masses and forces scale with mu)
  L: 1*s
  L0: 0.5*s
  r: 0.1*s
definitions:
  yb: r*sin(w*t)
  xb: sqrt(L**2 - yb**2)
  Ll: sqrt(xl**2 + yl**2)
  Lr: sqrt((xr - xb)**2 + (yr - yb)**2)
mass: [mu*k, mu*k, mu*k, mu*k]
forces:
  - "mu*(L0 - Ll)*xl/Ll"
  - "mu*((L0 - Ll)*yl/Ll - k*g*s)"
  - "mu*(L0 - Lr)*(xr - xb)/Lr"
  - "mu*((L0 - Lr)*(yr - yb)/Lr - k*g*s)"
constraints:
  holonomic:
    - "xb*xl + yb*yl"
    - "(xl - xr)**2 + (yl - yr)**2 - L**2"
initial:
  q: {xl: 0, yl: L0, xr: L, yr: L0}
  q_dot: {xl: -L0/L*s, yl: 0, xr: -L0/L*s, yr: 0}
  consistency: check
simulate:
  t_end: 3
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
output:
  samples: 301
