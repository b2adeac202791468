# Fault: singular mass matrix. Spherical coordinates (r, th, ph) with
# M = diag(m, m r^2, m r^2 sin(th)^2), det M = m^3 r^4 sin(th)^2 = 0 at the pole th = 0;
# r = 1 is held by a holonomic constraint. The impressed force pushes th to the pole
# (th'' = -g: th = 0.5 - g t^2/2 reaches 0 at t = 1) and has a ph component c, so that
# ph'' = c / sin(th)^2 is unbounded there: the motion cannot be continued through t = 1.
# Expected: exit 3, status "failed", the message names a time t <= 1 close to 1.
cdyn: 1
name: fault_singular_mass_sphere
coordinates: [r, th, ph]
parameters: {m: 1, g: 1, c: 0.1}
mass: ["m", "m*r**2", "m*r**2*sin(th)**2"]
forces: ["0", "-m*g*r**2", "c"]
constraints:
  holonomic: ["r - 1"]
initial: {q: {r: 1, th: 0.5, ph: 0}, q_dot: {r: 0, th: 0, ph: 0}}
simulate: {t_end: 2, max_wall_time: 20, max_steps: 200000}
output: {samples: 21}
