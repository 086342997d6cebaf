name: kuka-iiwa14
description: >-
  KUKA LBR iiwa 14 R820, 7-DoF, standard DH; straight up at q = 0, the tool point is the
  flange (d7 = 0.126 m from the wrist).
source: >-
  Kinematics and joint limits: KUKA's LBR iiwa 14 R820 specification (base to shoulder 0.36 m,
  shoulder to elbow 0.42 m, elbow to wrist 0.40 m, wrist to flange 0.126 m; limits
  +-170, +-120, +-170, +-120, +-170, +-120, +-175 deg). Masses: the link masses of the
  iiwa_stack description (4, 4, 3, 2.7, 1.7, 1.8, 0.3 kg); centres of mass and inertias are
  approximations (solid cylinders of 60-70 mm radius placed along each link), not KUKA data.
units: {length: m, angle: deg}
convention: dh
joints:
  - {name: iiwa_joint_1, theta: 0, d: 0.36, a: 0, alpha: -90, limits: [-170, 170],
     inertial: {mass: 4.0, com: [0, 0.09, -0.03], inertia: [0.0360, 0.0090, 0.0360, 0, 0, 0]}}
  - {name: iiwa_joint_2, theta: 0, d: 0, a: 0, alpha: 90, limits: [-120, 120],
     inertial: {mass: 4.0, com: [0, 0.03, 0.11], inertia: [0.0440, 0.0440, 0.0100, 0, 0, 0]}}
  - {name: iiwa_joint_3, theta: 0, d: 0.42, a: 0, alpha: 90, limits: [-170, 170],
     inertial: {mass: 3.0, com: [0, 0.03, -0.09], inertia: [0.0250, 0.0250, 0.0075, 0, 0, 0]}}
  - {name: iiwa_joint_4, theta: 0, d: 0, a: 0, alpha: -90, limits: [-120, 120],
     inertial: {mass: 2.7, com: [0, 0.03, 0.1], inertia: [0.0290, 0.0290, 0.0050, 0, 0, 0]}}
  - {name: iiwa_joint_5, theta: 0, d: 0.40, a: 0, alpha: -90, limits: [-170, 170],
     inertial: {mass: 1.7, com: [0, 0.07, -0.02], inertia: [0.0120, 0.0040, 0.0120, 0, 0, 0]}}
  - {name: iiwa_joint_6, theta: 0, d: 0, a: 0, alpha: 90, limits: [-120, 120],
     inertial: {mass: 1.8, com: [0, 0.0, 0.03], inertia: [0.0050, 0.0050, 0.0036, 0, 0, 0]}}
  - {name: iiwa_joint_7, theta: 0, d: 0.126, a: 0, alpha: 0, limits: [-175, 175],
     inertial: {mass: 0.3, com: [0, 0, -0.02], inertia: [0.0004, 0.0004, 0.0005, 0, 0, 0]}}
