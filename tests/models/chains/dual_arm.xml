<!-- synthetic: two 3-joint arms on one torso; only the right hand bears a site -->
<mujoco model="dual_arm">
  <worldbody>
    <body name="torso" pos="0 0 0.8">
      <inertial pos="0 0 0" mass="10" diaginertia="0.2 0.2 0.2"/>
      <body name="left_link1" pos="0 0.25 0.2"><joint name="left_j1" axis="0 0 1" range="-3 3"/>
        <inertial pos="0 0 0.1" mass="2" diaginertia="0.01 0.01 0.01"/>
        <body name="left_link2" pos="0 0 0.2"><joint name="left_j2" axis="0 1 0" range="-2 2"/>
          <inertial pos="0 0 0.1" mass="1.5" diaginertia="0.01 0.01 0.01"/>
          <body name="left_link3" pos="0 0 0.4"><joint name="left_j3" axis="0 1 0" range="-2 2"/>
            <inertial pos="0.1 0 0" mass="1" diaginertia="0.005 0.005 0.005"/>
            <body name="left_hand" pos="0.3 0 0"></body>
          </body>
        </body>
      </body>
      <body name="right_link1" pos="0 -0.25 0.2"><joint name="right_j1" axis="0 0 1" range="-3 3"/>
        <inertial pos="0 0 0.1" mass="2" diaginertia="0.01 0.01 0.01"/>
        <body name="right_link2" pos="0 0 0.2"><joint name="right_j2" axis="0 1 0" range="-2 2"/>
          <inertial pos="0 0 0.1" mass="1.5" diaginertia="0.01 0.01 0.01"/>
          <body name="right_link3" pos="0 0 0.4"><joint name="right_j3" axis="0 1 0" range="-2 2"/>
            <inertial pos="0.1 0 0" mass="1" diaginertia="0.005 0.005 0.005"/>
            <body name="right_hand" pos="0.3 0 0"><site name="right_tool" pos="0.05 0 0"/></body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
