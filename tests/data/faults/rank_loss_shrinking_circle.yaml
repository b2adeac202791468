# Fault: the constraint Jacobian loses rank. A unit point on a circle whose radius shrinks,
# phi = x^2 + y^2 - (1 - t)^2: A = [2x, 2y] -> 0 as the circle collapses to the origin at
# t = 1 (rank 1 -> 0). The constraint force is central, so the angular momentum
# L = x y' - y x' = 0.5 is conserved and the angular rate L / (1 - t)^2 is unbounded:
# no finite solution passes t = 1.
# Initial data: x = 1, y = 0, x' = -1 (phi_dot = 2 x x' + 2 y y' + 2 (1 - t) = 0), y' = 0.5.
# The step budget (max_steps 5000, not a wall-time limit) makes where it stops the same on
# every machine: t = 0.987-0.9997 depending on the method.
# Expected: exit 3, status "failed", the message names a time t <= 1 close to 1 and says
# that A (nearly) lost rank.
cdyn: 1
name: fault_rank_loss_shrinking_circle
coordinates: [x, y]
constraints:
  holonomic: ["x**2 + y**2 - (1 - t)**2"]
initial: {q: {x: 1, y: 0}, q_dot: {x: -1, y: 0.5}}
simulate: {t_end: 2, max_wall_time: 60, max_steps: 5000}
output: {samples: 21}
