# Case 5 of the stiff/extreme study: a constraint set that loses rank along the motion.
# What it tests: a unit point (x, y, z) on two cylinders parallel to z,
#   phi1 = x**2 + y**2 - 1 (fixed) and phi2 = (x - d(t))**2 + y**2 - 1 with
#   d(t) = 2 - (t - ts)**2. Their intersection is the line x = d/2,
#   y = s*sqrt(1 - s**2/4), s = t - ts (the smooth, analytic branch): the circles in
#   the (x, y) plane become tangent at t = ts = 1 (d = 2, point (1, 0)), where the rows
#   of A, [2x, 2y, 0] and [2(x - d), 2y, 0] = [2, 0, 0] and [-2, 0, 0], are parallel:
#   rank A = 1 < m = 2 at that instant only. z is free: z'' = -kz*z.
# Closed form: x = 1 - s**2/2, y = s*sqrt(1 - s**2/4), z = cos(t) (z(0) = 1, z_dot(0) = 0).
#   It is C-infinity through ts, with bounded constraint forces; the other intersection
#   point after ts (y = -|s|*sqrt(1 - s**2/4)) needs a jump of y_dot from +1 to -1, i.e.
#   an impulse, so it is not a solution of Eq. (5).
# Parameters: ts = 1, gy = 1 (a force on y, so that the Moore-Penrose choice matters at
#   ts), kz = 1. Initial data: z(0) = 1, z_dot(0) = 0 given; x, y, x_dot, y_dot solved
#   from the constraints (guess y < 0: x(0) = 0.5, y(0) = -sqrt(3)/2).
# Expected behaviour: a run must either pass ts on the smooth branch (closed form) or
#   stop and say that A lost rank at t ~ 1. Every method now stops at t ~ 0.9999 with
#   "the constraint Jacobian A lost rank ... the rows of constraints.holonomic[0],
#   constraints.holonomic[1] become dependent" (README, finding F4). Before the fix
#   (issue #5) DOP853/Radau stopped with "Required step size is less than spacing
#   between numbers", and RK45, BDF, LSODA and DOP853/constraint-velocity reported "ok"
#   on the wrong branch (y_dot flips sign at ts: error 1.73 after ts, residuals ~1e-10).
cdyn: 1
name: rank_loss_tangent_cylinders
description: "Point on two cylinders that become tangent at t = 1 (rank A drops from 2 to 1 at one instant)"
coordinates: [x, y, z]
parameters:
  ts: 1          # tangency time
  gy: 1          # force -gy on y
  kz: 1          # spring on z
definitions:
  d: 2 - (t - ts)**2
forces: ["0", "-gy", "-kz*z"]
constraints:
  holonomic:
    - "x**2 + y**2 - 1"
    - "(x - d)**2 + y**2 - 1"
initial:
  q: {z: 1}
  q_dot: {z: 0}
  guess: {x: 0.5, y: -0.8}
simulate:
  t_end: 2
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
  max_wall_time: 120
output:
  samples: 201
