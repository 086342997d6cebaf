<mujoco model="kuka-iiwa14">
  <compiler angle="radian" autolimits="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="base" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <body name="link1" pos="0.0 0.0 0.36" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
        <inertial pos="0.0 0.09 -0.03" mass="4.0" fullinertia="0.036 0.009 0.036 0.0 0.0 0.0" />
        <joint name="iiwa_joint_1" type="hinge" axis="0.0 -1.0 6.123233995736766e-17" pos="0.0 0.36 -2.2043642384652358e-17" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
        <geom type="capsule" fromto="0.0 0.36 -2.2043642384652358e-17 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
        <body name="link2" pos="0.0 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
          <inertial pos="0.0 0.03 0.11" mass="4.0" fullinertia="0.044 0.044 0.01 0.0 0.0 0.0" />
          <joint name="iiwa_joint_2" type="hinge" axis="0.0 1.0 6.123233995736766e-17" pos="0.0 0.0 0.0" range="-2.0943951023931953 2.0943951023931953" limited="true" armature="0.05" />
          <body name="link3" pos="0.0 0.0 0.42" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
            <inertial pos="0.0 0.03 -0.09" mass="3.0" fullinertia="0.025 0.025 0.0075 0.0 0.0 0.0" />
            <joint name="iiwa_joint_3" type="hinge" axis="0.0 1.0 6.123233995736766e-17" pos="0.0 -0.42 -2.5717582782094416e-17" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
            <geom type="capsule" fromto="0.0 -0.42 -2.5717582782094416e-17 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
            <body name="link4" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
              <inertial pos="0.0 0.03 0.1" mass="2.7" fullinertia="0.029 0.029 0.005 0.0 0.0 0.0" />
              <joint name="iiwa_joint_4" type="hinge" axis="0.0 -1.0 6.123233995736766e-17" pos="0.0 0.0 0.0" range="-2.0943951023931953 2.0943951023931953" limited="true" armature="0.05" />
              <body name="link5" pos="0.0 0.0 0.4" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
                <inertial pos="0.0 0.07 -0.02" mass="1.7" fullinertia="0.012 0.004 0.012 0.0 0.0 0.0" />
                <joint name="iiwa_joint_5" type="hinge" axis="0.0 -1.0 6.123233995736766e-17" pos="0.0 0.4 -2.4492935982947065e-17" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
                <geom type="capsule" fromto="0.0 0.4 -2.4492935982947065e-17 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
                <body name="link6" pos="0.0 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
                  <inertial pos="0.0 0.0 0.03" mass="1.8" fullinertia="0.005 0.005 0.0036 0.0 0.0 0.0" />
                  <joint name="iiwa_joint_6" type="hinge" axis="0.0 1.0 6.123233995736766e-17" pos="0.0 0.0 0.0" range="-2.0943951023931953 2.0943951023931953" limited="true" armature="0.05" />
                  <body name="link7" pos="0.0 0.0 0.126" quat="1.0 0.0 0.0 0.0">
                    <inertial pos="0.0 0.0 -0.02" mass="0.3" fullinertia="0.0004 0.0004 0.0005 0.0 0.0 0.0" />
                    <joint name="iiwa_joint_7" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 -0.126" range="-3.0543261909900767 3.0543261909900767" limited="true" armature="0.05" />
                    <geom type="capsule" fromto="0.0 0.0 -0.126 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
                    <site name="tool" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0" size="0.01" />
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_iiwa_joint_1" joint="iiwa_joint_1" kp="2000.0" dampratio="1.0" />
    <position name="servo_iiwa_joint_2" joint="iiwa_joint_2" kp="2000.0" dampratio="1.0" />
    <position name="servo_iiwa_joint_3" joint="iiwa_joint_3" kp="2000.0" dampratio="1.0" />
    <position name="servo_iiwa_joint_4" joint="iiwa_joint_4" kp="2000.0" dampratio="1.0" />
    <position name="servo_iiwa_joint_5" joint="iiwa_joint_5" kp="2000.0" dampratio="1.0" />
    <position name="servo_iiwa_joint_6" joint="iiwa_joint_6" kp="2000.0" dampratio="1.0" />
    <position name="servo_iiwa_joint_7" joint="iiwa_joint_7" kp="2000.0" dampratio="1.0" />
  </actuator>
</mujoco>
