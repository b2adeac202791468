# Case 2 of the stiff/extreme study: a strongly overdamped constrained oscillator.
# What it tests: a unit mass point (x1, x2) on the line phi = x1 - x2 = 0, with a spring
#   acting on x1 only and a dashpot acting on x2 only (so the constraint force is not
#   zero: it transfers the spring to the damped direction and back). Along the line,
#   u = (x1 + x2)/sqrt(2) obeys u'' + c*u' + k*u = 0 exactly (forces -2k*x1, -2c*x2_dot
#   project to -k*u, -c*u_dot), i.e. unit mass, stiffness k = 1 and damping c = 1e4:
#   damping ratio c/(2*sqrt(k)) = 5000.
# Parameters: k = 1, c = 1e4; u(0) = u0 = 1, u_dot(0) = v0 = 0.
# Closed form: u = (s2*exp(s1*t) - s1*exp(s2*t))/(s2 - s1) with
#   s1 = -2k/(c + sqrt(c^2 - 4k)) ~ -1e-4 and s2 = -(c + sqrt(c^2 - 4k))/2 ~ -1e4.
# Expected behaviour: eigenvalue spread 1e8; `method: auto` picks Radau, which needs
#   ~27 steps; DOP853 and RK45 are flagged stiff_bound and need ~15600 and ~30200
#   steps (h*rho(J) pinned at the stability boundary), i.e. ~580x resp. ~1100x as many.
#   All methods match the closed form to ~1e-11 in u (explicit methods: velocity
#   error ~4e-8 = 40 atol, the typical noise of a stability-bound explicit run).
cdyn: 1
name: strong_damping
description: "Overdamped (zeta = 5000) oscillator on a line: spring on x1, dashpot on x2, constraint x1 = x2"
coordinates: [x1, x2]
parameters:
  k: 1
  c: 1e4
  u0: 1
  v0: 0
forces: ["-2*k*x1", "-2*c*x2_dot"]
constraints:
  holonomic: ["x1 - x2"]
initial:
  q: {x1: u0/sqrt(2), x2: u0/sqrt(2)}
  q_dot: {x1: v0/sqrt(2), x2: v0/sqrt(2)}
  consistency: check
simulate:
  t_end: 10
  method: auto
  rtol: 1e-6
  atol: 1e-9
output:
  samples: 101
