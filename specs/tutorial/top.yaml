cdyn: 1
name: top
parameters: {I1: 1, I3: 0.4, m: 1, g: 9.81, l: 0.3, th0: 0.8, ph_dot0: 1, ps_dot0: 12}
bodies:
  top:
    mass: m
    inertia: [I1 - m*l**2, I1 - m*l**2, I3]   # about the centre of mass
    centre_of_mass: [0, 0, l]
    position: fixed                           # the tip stays at the origin
    draw: {disk: {radius: sqrt(2*I3/m), thickness: 0.05}}   # for cdyn animate
    initial:
      orientation: {euler: [0, th0, 0]}       # tilted by th0 about x
      euler_rates: [ph_dot0, 0, ps_dot0]      # precession and spin
potential: m*g*top_cz                         # top_cz: the centre of mass's height
invariants:
  p_ph: top_Lz                                # angular momentum about the vertical
  p_ps: top_L3                                # ... about the symmetry axis
simulate: {t_end: 10, rtol: 1e-12, atol: 1e-14}
