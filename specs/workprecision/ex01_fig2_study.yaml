# The paper's Fig. 2 as a work-precision study (Udwadia & Bulatovic, Example 1, Eq. 18):
# the same tolerance, three formulations, orders of magnitude apart in constraint drift.
# Fig. 2(b): `standard` integrates [x1, x2, x1_dot, x2_dot]; its holonomic residual grows
# with t far above the tolerance (the shadow equation q1'' = 0 is Lyapunov-unstable).
# Fig. 2(c): `constraint-velocity` takes x1_dot from the velocity constraint (Eq. 129).
# The paper uses MATLAB's order 8-9 RK with rtol 2.5e-13, atol 1e-14 on [0, 2000];
# run it with:  cdyn workprecision specs/workprecision/ex01_fig2_study.yaml --tolerances 2.5e-13 \
#               --atol-ratio 0.04 --t-end 2000
# The default study below is shorter (t_end 200) so that it completes in about a minute.
# The reference is computed by cdyn (DOP853 and Radau at much tighter tolerances).
cdyn: 1
name: ex01_fig2_study
description: "Example 1: Fig. 2 as a work-precision study (standard vs constraint-velocity vs projection)"
coordinates: [x1, x2]
parameters: {k1: 1, k2: -1, g: 1}
forces: ["-k1*x1", "-k2*x2"]
constraints:
  holonomic: ["x1 - x2**2/2 - g*sin(t)"]
initial:
  q: {x2: 0.5}
  q_dot: {x2: 0.5}
simulate: {t_end: 200, rtol: 2.5e-13, atol: 1e-14}
workprecision:
  methods: [DOP853]
  formulations: [standard, constraint-velocity, projection, baumgarte]
  tolerances: "1e-6:1e-12:4"
  t_end: 200
