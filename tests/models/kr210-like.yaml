name: kr210-like
description: >-
  A 6-DoF heavy industrial arm in the class of the KUKA KR 210 R2700 (about 1 t, 210 kg
  payload), standard DH; used by the tests to check that heavy arms settle in simulation and
  calibrate. Upper arm horizontal at q2 = 0, upright at q2 = -90 deg.
source: >-
  Link lengths from KUKA's published KR 210 R2700 dimensions (shoulder offset a1 = 0.35 m,
  shoulder height d1 = 0.675 m, upper arm a2 = 1.15 m, elbow offset a3 = 0.041 m, forearm
  d4 = 1.0 m, flange d6 = 0.24 m) and its axis ranges. Masses and inertias are our own
  estimates (boxes and rods: column 400 kg, upper arm 200 kg, elbow housing with the wrist
  motors 150 kg, forearm 60 kg, wrist 30 kg, a 200 kg payload on the flange), not KUKA data.
units: {length: m, angle: deg}
convention: dh
joints:
  - {name: a1, theta: 0, d: 0.675, a: 0.35, alpha: -90, limits: [-185, 185],
     inertial: {mass: 400.0, com: [-0.2, 0.3, 0.0], inertia: [40.0, 35.0, 40.0, 0, 0, 0]}}
  - {name: a2, theta: 0, d: 0, a: 1.15, alpha: 0, limits: [-140, -5],
     inertial: {mass: 200.0, com: [-0.6, 0.0, 0.15], inertia: [6.0, 23.0, 23.0, 0, 0, 0]}}
  - {name: a3, theta: 0, d: 0, a: 0.041, alpha: -90, limits: [-120, 155],
     inertial: {mass: 150.0, com: [0.0, 0.0, -0.15], inertia: [8.0, 8.0, 4.0, 0, 0, 0]}}
  - {name: a4, theta: 0, d: 1.0, a: 0, alpha: 90, limits: [-350, 350],
     inertial: {mass: 60.0, com: [0.0, 0.5, 0.0], inertia: [5.0, 0.5, 5.0, 0, 0, 0]}}
  - {name: a5, theta: 0, d: 0, a: 0, alpha: -90, limits: [-122.5, 122.5],
     inertial: {mass: 30.0, com: [0.0, 0.0, 0.05], inertia: [0.3, 0.3, 0.3, 0, 0, 0]}}
  - {name: a6, theta: 0, d: 0.24, a: 0, alpha: 0, limits: [-350, 350],
     inertial: {mass: 200.0, com: [0.0, 0.0, 0.15], inertia: [6.0, 6.0, 4.0, 0, 0, 0]}}
