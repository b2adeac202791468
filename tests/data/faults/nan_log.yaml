# Fault: NaN from the right-hand side. x'' = log(x) from x = 1, x' = -2: x falls to 0 (the
# force is integrable there, the velocity stays finite) and log(x) is NaN for x < 0.
# The contact time t* (x(t*) = 0) is computed independently in tests/run/test_faults.py.
# Expected: exit 3, status "failed", the message names a time t <= t*, close to t*.
cdyn: 1
name: fault_nan_log
coordinates: [x]
forces: ["log(x)"]
initial: {q: {x: 1}, q_dot: {x: -2}}
simulate: {t_end: 3, max_wall_time: 20, max_steps: 200000}
output: {samples: 31}
