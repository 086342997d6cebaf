<mujoco model="torso-arm">
  <compiler angle="radian" autolimits="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="base" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <body name="link1" pos="0.0 0.0 0.6" quat="1.0 0.0 0.0 0.0">
        <inertial pos="0.0 0.0 0.0" mass="0.1" fullinertia="0.0001 0.0001 0.0001 0.0 0.0 0.0" />
        <joint name="torso_lift" type="slide" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="0.0 0.35" limited="true" armature="0.05" />
        <geom type="capsule" fromto="0.0 0.0 -0.6 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
        <body name="link2" pos="0.15 0.0 0.1" quat="1.0 0.0 0.0 0.0">
          <inertial pos="0.0 0.0 0.0" mass="0.1" fullinertia="0.0001 0.0001 0.0001 0.0 0.0 0.0" />
          <joint name="arm_1" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.792526803190927 2.792526803190927" limited="true" armature="0.05" />
          <geom type="capsule" fromto="-0.15 0.0 -0.1 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
          <body name="link3" pos="0.05 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
            <inertial pos="0.0 0.0 0.0" mass="0.1" fullinertia="0.0001 0.0001 0.0001 0.0 0.0 0.0" />
            <joint name="arm_2" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.0943951023931953 2.0943951023931953" limited="true" armature="0.05" />
            <geom type="capsule" fromto="-0.05 0.0 0.0 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
            <body name="link4" pos="0.0 -0.3 1.8369701987210297e-17" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
              <inertial pos="0.0 0.0 0.0" mass="0.1" fullinertia="0.0001 0.0001 0.0001 0.0 0.0 0.0" />
              <joint name="arm_3" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
              <geom type="capsule" fromto="0.0 0.0 -0.3 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
              <site name="tool" pos="0.1 0.0 0.05" quat="1.0 0.0 0.0 0.0" size="0.01" />
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_torso_lift" joint="torso_lift" kp="2000.0" dampratio="1.0" />
    <position name="servo_arm_1" joint="arm_1" kp="2000.0" dampratio="1.0" />
    <position name="servo_arm_2" joint="arm_2" kp="2000.0" dampratio="1.0" />
    <position name="servo_arm_3" joint="arm_3" kp="2000.0" dampratio="1.0" />
  </actuator>
</mujoco>
