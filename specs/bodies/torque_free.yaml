# A free rigid body without forces (no gravity): Euler's equations
#   I1 w1' = (I2 - I3) w2 w3 (and cyclic)
# in the body frame, with the orientation as a unit quaternion. I1, I2, I3 are the
# principal moments, w1, w2, w3 the body-frame angular velocity at the start, the
# orientation at the start the identity. For I1 < I2 < I3 the components are Jacobi
# elliptic functions of t; a spin close to the intermediate axis (w2 large, w1 and w3
# small) flips over and back (the tennis-racket effect), one about the largest or the
# smallest axis stays close to it. Try: cdyn run specs/bodies/torque_free.yaml
#   --set w1=0.01 --set w2=2 --set w3=0.01
# Conserved: the energy, and the angular momentum (world frame, about the centre of mass).
cdyn: 1
name: torque_free
description: torque-free asymmetric rigid body (Euler's equations with a quaternion)
parameters:
  I1: 1
  I2: 2
  I3: 3
  w1: 1
  w2: 0.5
  w3: 0.8
  m: 1
bodies:
  body:
    mass: m
    inertia: [I1, I2, I3]
    position: free
    # cdyn animate: the plate of the default moments (I3 = I1 + I2: a lamina of sides
    # sqrt(6 (I2 + I3 - I1) / m) = 4.9 and sqrt(6 (I1 + I3 - I2) / m) = 3.5), drawn 0.1
    # thick (numbers: a --set of the moments changes the motion, not the picture)
    draw: {box: [4.9, 3.5, 0.1]}
    initial:
      position: [0, 0, 0]
      velocity: [0, 0, 0]
      omega_body: [w1, w2, w3]
invariants:
  L_x: body_Lx
  L_y: body_Ly
  L_z: body_Lz
simulate:
  t_end: 20
  rtol: 1e-12
  atol: 1e-14
output:
  samples: 2001
