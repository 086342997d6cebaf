name: torso-arm
description: >-
  A test arm on a prismatic torso lift (0 to 0.35 m, as TIAGo's), then three revolute joints,
  modified DH.
source: our own numbers, for the joint-limit tests.
units: {length: m, angle: deg}
convention: mdh
tool: {xyz: [0.1, 0, 0.05], rpy: [0, 0, 0]}
joints:
  - {name: torso_lift, type: prismatic, theta: 0, d: 0.6, a: 0, alpha: 0, limits: [0, 0.35]}
  - {name: arm_1, theta: 0, d: 0.1, a: 0.15, alpha: 0, limits: [-160, 160]}
  - {name: arm_2, theta: 0, d: 0, a: 0.05, alpha: -90, limits: [-120, 120]}
  - {name: arm_3, theta: 0, d: 0.3, a: 0, alpha: 90, limits: [-170, 170]}
