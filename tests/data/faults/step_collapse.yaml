# Fault: step-size collapse with a finite state. x'' = 1/sqrt(1 - t): x and x' stay finite
# up to t = 1 (x' = 2 - 2 sqrt(1 - t)), but x''' is unbounded there and the force is NaN
# after it, so the step size must shrink towards t = 1 and the run cannot pass it.
# Expected: exit 3, status "failed", the message names a time t <= 1 close to 1.
cdyn: 1
name: fault_step_collapse
coordinates: [x]
forces: ["1/sqrt(1 - t)"]
initial: {q: {x: 0}, q_dot: {x: 0}}
simulate: {t_end: 2, max_wall_time: 20, max_steps: 200000}
output: {samples: 21}
