<mujoco model="paper-arm">
  <compiler angle="radian" autolimits="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="base" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <body name="link1" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
        <inertial pos="0.0 0.0 0.0" mass="1.2" fullinertia="0.002 0.002 0.0015 0.0 0.0 0.0" />
        <joint name="shoulder_1" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
        <body name="link2" pos="0.0 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
          <inertial pos="0.0 0.0 0.0" mass="1.0" fullinertia="0.0015 0.0015 0.0012 0.0 0.0 0.0" />
          <joint name="shoulder_2" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
          <body name="link3" pos="0.0 -0.3605 2.2074258554631042e-17" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
            <inertial pos="0.0 0.0 -0.18025" mass="2.3" fullinertia="0.02608 0.02608 0.00233 0.0 0.0 0.0" />
            <joint name="upper_arm" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
            <geom type="capsule" fromto="0.0 0.0 -0.3605 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
            <body name="link4" pos="0.0 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
              <inertial pos="0.0 0.0 0.0" mass="0.9" fullinertia="0.0012 0.0012 0.0009 0.0 0.0 0.0" />
              <joint name="elbow" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.6179938779914944 2.6179938779914944" limited="true" armature="0.05" />
              <body name="link5" pos="0.0 0.265 1.622657008870243e-17" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
                <inertial pos="0.0 0.0 -0.1325" mass="1.3" fullinertia="0.00813 0.00813 0.00104 0.0 0.0 0.0" />
                <joint name="forearm" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
                <geom type="capsule" fromto="0.0 0.0 -0.265 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
                <body name="link6" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
                  <inertial pos="0.0 0.0 0.0" mass="0.4" fullinertia="0.0003 0.0003 0.00025 0.0 0.0 0.0" />
                  <joint name="wrist_1" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.0943951023931953 2.0943951023931953" limited="true" armature="0.05" />
                  <body name="link7" pos="0.0 0.0 0.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
                    <inertial pos="0.0 0.0 0.08" mass="0.5" fullinertia="0.00113 0.0014 0.0004 0.0 0.0 0.0" />
                    <joint name="wrist_2" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.9670597283903604 2.9670597283903604" limited="true" armature="0.05" />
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
    <position name="servo_shoulder_1" joint="shoulder_1" kp="2000.0" dampratio="1.0" />
    <position name="servo_shoulder_2" joint="shoulder_2" kp="2000.0" dampratio="1.0" />
    <position name="servo_upper_arm" joint="upper_arm" kp="2000.0" dampratio="1.0" />
    <position name="servo_elbow" joint="elbow" kp="2000.0" dampratio="1.0" />
    <position name="servo_forearm" joint="forearm" kp="2000.0" dampratio="1.0" />
    <position name="servo_wrist_1" joint="wrist_1" kp="2000.0" dampratio="1.0" />
    <position name="servo_wrist_2" joint="wrist_2" kp="2000.0" dampratio="1.0" />
  </actuator>
</mujoco>
