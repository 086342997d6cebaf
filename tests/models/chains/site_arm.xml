<!-- synthetic: a 6-joint arm beside a 1-joint head (a side branch), its only site on a flange body;
     a texture whose file is absent, and a mesh that is absent -->
<mujoco model="site_arm">
  <compiler angle="radian" texturedir="textures" meshdir="meshes"/>
  <asset>
    <texture name="skin" type="2d" file="missing_skin.png"/>
    <material name="painted" texture="skin"/>
    <mesh name="shell" file="shell.stl"/>
  </asset>
  <worldbody>
    <body name="base" pos="0 0 0.1">
      <geom type="mesh" mesh="shell"/>
      <inertial pos="0 0 0" mass="4" diaginertia="0.02 0.02 0.02"/>
      <body name="link1" pos="0 0 0.3">
        <joint name="j1" axis="0 0 1" range="-3 3"/>
        <inertial pos="0 0 0.05" mass="2" diaginertia="0.01 0.01 0.01"/>
        <body name="head" pos="0 0.1 0.2">
          <joint name="head_pan" axis="0 0 1" range="-1 1"/>
          <geom size="0.05" material="painted" mass="0.5"/>
        </body>
        <body name="link2" pos="0.1 0 0.2"><joint name="j2" axis="0 1 0" range="-2 2"/>
          <inertial pos="0 0 0.2" mass="2" diaginertia="0.01 0.01 0.01"/>
          <body name="link3" pos="0 0 0.5"><joint name="j3" axis="0 1 0" range="-2 2"/>
            <inertial pos="0.2 0 0" mass="1.5" diaginertia="0.01 0.01 0.01"/>
            <body name="link4" pos="0.4 0 0"><joint name="j4" axis="1 0 0" range="-3 3"/>
              <inertial pos="0.05 0 0" mass="1" diaginertia="0.005 0.005 0.005"/>
              <body name="link5" pos="0.1 0 0"><joint name="j5" axis="0 1 0" range="-2 2"/>
                <inertial pos="0.05 0 0" mass="0.8" diaginertia="0.004 0.004 0.004"/>
                <body name="link6" pos="0.08 0 0"><joint name="j6" axis="1 0 0" range="-3 3"/>
                  <inertial pos="0.02 0 0" mass="0.5" diaginertia="0.002 0.002 0.002"/>
                  <body name="flange" pos="0.03 0 0">
                    <site name="attachment_site" pos="0.01 0 0" quat="0.7071067811865476 0 0.7071067811865476 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
