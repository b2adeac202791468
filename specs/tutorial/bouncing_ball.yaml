cdyn: 1
name: bouncing_ball
description: >-
  a ball dropped from height h onto a floor y >= 0 with restitution e: apexes h e^(2k),
  infinitely many impacts before the rest time sqrt(2h/g) (1+e)/(1-e) (Zeno), then
  resting on the floor
parameters: {g: 9.81, h: 1, e: 0.5}
coordinates: [y]
potential: g*y
constraints:
  unilateral:
    - {gap: y, restitution: e, name: floor}
initial: {q: {y: h}, q_dot: {y: 0}}
simulate: {t_end: 2, rtol: 1e-12, atol: 1e-12}
output: {samples: 401}
draw: {points: {ball: [0, y]}}   # cdyn animate: the ball above its floor
