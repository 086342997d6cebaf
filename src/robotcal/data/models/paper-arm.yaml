# 7-DoF left arm of a life-size humanoid: the case study of
# "Non-linear Parameter Identification for Humanoid Robot Components" (Table 1 and Table 3).
name: paper-arm
description: >-
  7-DoF humanoid arm in modified (Craig) DH, design values of the paper's Table 1.
  At q = 0 the arm hangs straight down from the shoulder (upper arm d3, forearm d5).
  The end-effector point is the origin of frame 7 (the wrist centre), as in the paper's T_7^0.
source: >-
  Kinematics: paper Table 1 (design) and Table 3 identified row (as-built). Masses and inertias
  are not in the paper: segment masses follow Winter's anthropometric fractions of an 80 kg body
  (upper arm 2.8 %, forearm 1.6 %, hand 0.6 %) raised for actuator housings, and the inertias
  are those of solid cylinders (upper arm r = 45 mm, forearm r = 40 mm) and small boxes about
  the centres of mass.
units: {length: m, angle: deg}
convention: mdh
base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
tool: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
joints:
  - name: shoulder_1
    theta: 0
    d: 0
    a: 0
    alpha: 0
    limits: [-170, 170]
    inertial: {mass: 1.2, com: [0, 0, 0], inertia: [0.0020, 0.0020, 0.0015, 0, 0, 0]}
  - name: shoulder_2
    theta: 0
    d: 0
    a: 0
    alpha: 90
    limits: [-170, 170]
    inertial: {mass: 1.0, com: [0, 0, 0], inertia: [0.0015, 0.0015, 0.0012, 0, 0, 0]}
  - name: upper_arm
    theta: 0
    d: 0.3605
    a: 0
    alpha: 90
    limits: [-170, 170]
    # upper arm: solid cylinder, 2.3 kg, r = 0.045 m, length 0.3605 m, from shoulder to elbow
    inertial: {mass: 2.3, com: [0, 0, -0.18025], inertia: [0.02608, 0.02608, 0.00233, 0, 0, 0]}
  - name: elbow
    theta: 0
    d: 0
    a: 0
    alpha: 90
    limits: [-150, 150]
    inertial: {mass: 0.9, com: [0, 0, 0], inertia: [0.0012, 0.0012, 0.0009, 0, 0, 0]}
  - name: forearm
    theta: 0
    d: 0.265
    a: 0
    alpha: -90
    limits: [-170, 170]
    # forearm: solid cylinder, 1.3 kg, r = 0.040 m, length 0.265 m, from elbow to wrist
    inertial: {mass: 1.3, com: [0, 0, -0.1325], inertia: [0.00813, 0.00813, 0.00104, 0, 0, 0]}
  - name: wrist_1
    theta: 0
    d: 0
    a: 0
    alpha: -90
    limits: [-120, 120]
    inertial: {mass: 0.4, com: [0, 0, 0], inertia: [0.00030, 0.00030, 0.00025, 0, 0, 0]}
  - name: wrist_2
    theta: 0
    d: 0
    a: 0
    alpha: 90
    limits: [-170, 170]
    # hand: 0.5 kg box 0.09 x 0.04 x 0.16 m, centre 0.08 m beyond the wrist
    inertial: {mass: 0.5, com: [0, 0, 0.08], inertia: [0.00113, 0.00140, 0.00040, 0, 0, 0]}
# The simulated as-built arm of the demo: the paper's identified values (Table 3).
as_built:
  d1: 0.0028
  d2: 0.0002
  d3: 0.3636
  d4: 0.0015
  d5: 0.2650
  d6: 0.0015
  d7: 0.0005
