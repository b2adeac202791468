cdyn: 1
name: spring_chain
description: >-
  planar chain of N unit point masses under gravity hanging from a pivot at the origin,
  each link a stiff spring (stiffness K, rest length L) with a strong dashpot along it (c)
  instead of a rigid rod: no constraints, n = 2N. Stiff: the link modes decay at up to
  ~4c = 4e6 1/s (an explicit method needs ~600,000 steps per second of motion), creep at
  ~K/c = 100 1/s, and the chain swings at ~3 rad/s; --set N=300 for 300 links
parameters: {N: 3, g: 9.81, L: 1, K: 1e8, c: 1e6}
indices: {i: 1..N}
coordinates: ["x[i], y[i]"]
# the pivot; x[N+1], y[N+1] are never felt (the factor Min(N - i, 1) is 0 at i = N,
# the free end) but the template of link i+1 names them
boundary: {"x[0]": 0, "y[0]": 0, "x[N+1]": 0, "y[N+1]": 0}
definitions:
  l[i]: sqrt((x[i] - x[i-1])**2 + (y[i] - y[i-1])**2)    # length of link i (mass i-1 to i)
  # the same of link i+1 (mass i to i+1) written out: a definition is not read outside 1..N
  e[i]: sqrt((x[i+1] - x[i])**2 + (y[i+1] - y[i])**2)
  # rate of lengthening of link i times its length, and of link i+1
  ldot[i]: (x[i] - x[i-1])*(x_dot[i] - x_dot[i-1]) + (y[i] - y[i-1])*(y_dot[i] - y_dot[i-1])
  edot[i]: (x[i+1] - x[i])*(x_dot[i+1] - x_dot[i]) + (y[i+1] - y[i])*(y_dot[i+1] - y_dot[i])
# link i pulls mass i towards mass i-1 with its tension (spring plus dashpot along it),
# K (l - L) + c l_dot, and link i+1 towards mass i+1, except at the free end (i = N)
forces:
  "x[i]": -(K*(l[i] - L) + c*ldot[i]/l[i])*(x[i] - x[i-1])/l[i] + Min(N - i, 1)*(K*(e[i] - L) + c*edot[i]/e[i])*(x[i+1] - x[i])/e[i]
  "y[i]": -g - (K*(l[i] - L) + c*ldot[i]/l[i])*(y[i] - y[i-1])/l[i] + Min(N - i, 1)*(K*(e[i] - L) + c*edot[i]/e[i])*(y[i+1] - y[i])/e[i]
initial:                                 # at rest on a line 30 degrees below the horizontal
  q: {"x[i]": "i*L*cos(pi/6)", "y[i]": "-i*L*sin(pi/6)"}
  q_dot: {"x[i]": 0, "y[i]": 0}
simulate: {t_end: 1, method: Radau, rtol: 1e-6, atol: 1e-8}
output: {samples: 101}
