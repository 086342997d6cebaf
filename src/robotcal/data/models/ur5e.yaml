name: ur5e
description: >-
  Universal Robots UR5e, 6-DoF, standard DH as published by Universal Robots; joints 2, 3 and 4
  have parallel axes, so rows 2 and 3 carry the Hayati beta.
source: >-
  Kinematics, masses and centres of mass: Universal Robots' published DH and dynamics
  parameters for the UR5e (d1 0.1625, a2 -0.425, a3 -0.3922, d4 0.1333, d5 0.0997,
  d6 0.0996 m; masses 3.761, 8.058, 2.846, 1.37, 1.3, 0.365 kg). Inertias are approximations
  (solid cylinders for the upper arm and forearm, spheres for the wrist links), not UR data.
  Joint limits +-360 deg.
units: {length: m, angle: deg}
convention: dh
joints:
  - {name: shoulder_pan, theta: 0, d: 0.1625, a: 0, alpha: 90, limits: [-360, 360],
     inertial: {mass: 3.761, com: [0, -0.02561, 0.00193], inertia: [0.0102, 0.0102, 0.0067, 0, 0, 0]}}
  - {name: shoulder_lift, theta: 0, d: 0, a: -0.425, alpha: 0, limits: [-360, 360],
     inertial: {mass: 8.058, com: [0.2125, 0, 0.11336], inertia: [0.0145, 0.1285, 0.1285, 0, 0, 0]}}
  - {name: elbow, theta: 0, d: 0, a: -0.3922, alpha: 0, limits: [-360, 360],
     inertial: {mass: 2.846, com: [0.15, 0, 0.0265], inertia: [0.0036, 0.0382, 0.0382, 0, 0, 0]}}
  - {name: wrist_1, theta: 0, d: 0.1333, a: 0, alpha: 90, limits: [-360, 360],
     inertial: {mass: 1.37, com: [0, -0.0018, 0.01634], inertia: [0.0020, 0.0020, 0.0020, 0, 0, 0]}}
  - {name: wrist_2, theta: 0, d: 0.0997, a: 0, alpha: -90, limits: [-360, 360],
     inertial: {mass: 1.3, com: [0, 0.0018, 0.01634], inertia: [0.0019, 0.0019, 0.0019, 0, 0, 0]}}
  - {name: wrist_3, theta: 0, d: 0.0996, a: 0, alpha: 0, limits: [-360, 360],
     inertial: {mass: 0.365, com: [0, 0, -0.001159], inertia: [0.00025, 0.00025, 0.00025, 0, 0, 0]}}
