# Ziegler's double pendulum: two rigid massless rods of length l, a point mass m1 = 2*m at
# the middle joint and m2 = m at the free end, rotational springs k at both joints, and a
# follower load P at the free end, always along the second rod (towards the base). No
# gravity. th1, th2: the rods' angles from the upright column.
#   T = m1*l**2*th1_dot**2/2 + m2*l**2*(th1_dot**2 + th2_dot**2
#         + 2*cos(th1 - th2)*th1_dot*th2_dot)/2,
#   V = k*th1**2/2 + k*(th2 - th1)**2/2,
#   follower load (an impressed generalized force, not a potential one): the force
#     -P*(sin(th2), cos(th2)) at the tip r = l*(sin th1 + sin th2, cos th1 + cos th2) does
#     the virtual work Q1 = P*l*sin(th1 - th2), Q2 = 0 (circulatory: no potential);
#   equal joint dampers D = c*th1_dot**2/2 + c*(th2_dot - th1_dot)**2/2.
# Linearised at the upright equilibrium th1 = th2 = 0 (the only one):
#   M = m*l**2*[[3, 1], [1, 1]],  K = [[2*k - P*l, P*l - k], [-k, k]],  C = c*[[2, -1], [-1, 1]].
# Undamped (c = 0): det(lam**2*M + K) = 0 gives 2*mu**2 + (7 - 2*P)*mu + 1 = 0 (mu = lam**2,
#   m = l = k = 1): flutter where the two pairs merge, P = (7/2 - sqrt(2))*k/l = 2.0858.
# Damped (c > 0): a Hopf load below it, tending to 41/28*k/l = 1.4643 as c -> 0 (Ziegler's
#   destabilisation paradox).
#   cdyn continue specs/stability/ziegler_pendulum.yaml --param P=0:3 --set c=0
cdyn: 1
name: ziegler_pendulum
description: "Ziegler's double pendulum with a follower load P: flutter (undamped) and Hopf (damped)"
coordinates: [th1, th2]
parameters:
  m: 1
  l: 1
  k: 1
  P: 1           # follower load; flutter at (7/2 - sqrt(2))*k/l without damping
  c: 0.1         # joint dampers (both joints)
  th10: 0.01
kinetic_energy: "m*l**2*th1_dot**2 + m*l**2*(th1_dot**2 + th2_dot**2 + 2*cos(th1 - th2)*th1_dot*th2_dot)/2"
potential: "k*th1**2/2 + k*(th2 - th1)**2/2"
dissipation: "c*th1_dot**2/2 + c*(th2_dot - th1_dot)**2/2"
forces: ["P*l*sin(th1 - th2)", "0"]
initial:
  q: {th1: th10, th2: 0}
  q_dot: {th1: 0, th2: 0}
simulate:
  t_end: 50
  method: DOP853
  rtol: 1e-10
  atol: 1e-12
equilibria:
  bounds: {th1: [-3, 3], th2: [-3, 3]}
  symbolic_timeout: 1   # sympy does not solve the trigonometric system; the numeric search does
