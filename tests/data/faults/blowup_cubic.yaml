# Fault: finite-time blow-up. q'' = 2 q^3 with q(0) = 1, q'(0) = 1 has the solution
# q = 1/(1 - t) (check: q' = q^2, q'' = 2 q q' = 2 q^3), which leaves every float at t = 1.
# Expected: exit 3, status "failed", the message names a time t <= 1 close to 1.
cdyn: 1
name: fault_blowup_cubic
coordinates: [x]
forces: ["2*x**3"]
initial: {q: {x: 1}, q_dot: {x: 1}}
simulate: {t_end: 3, max_wall_time: 20, max_steps: 200000}
output: {samples: 31}
