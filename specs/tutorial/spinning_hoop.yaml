# A bead on a hoop of radius R spinning at Omega about its vertical diameter, in the
# hoop's frame; theta is measured from the bottom, Omega2 = Omega**2.
cdyn: 1
name: spinning_hoop
coordinates: [theta]
parameters: {m: 1, g: 9.81, R: 1, Omega2: 4}
kinetic_energy: "m*R**2*(theta_dot**2 + Omega2*sin(theta)**2)/2"
potential: "-m*g*R*cos(theta)"
initial:
  q: {theta: 0.3}
  q_dot: {theta: 0}
equilibria:
  bounds: {theta: [-3.5, 3.5]}
