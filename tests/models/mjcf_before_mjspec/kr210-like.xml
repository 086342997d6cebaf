<mujoco model="kr210-like">
  <compiler angle="radian" autolimits="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="base" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <body name="link1" pos="0.35 0.0 0.675" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
        <inertial pos="-0.2 0.3 0.0" mass="400.0" fullinertia="40.0 35.0 40.0 0.0 0.0 0.0" />
        <joint name="a1" type="hinge" axis="0.0 -1.0 6.123233995736766e-17" pos="-0.35 0.675 -4.133182947122317e-17" range="-3.2288591161895095 3.2288591161895095" limited="true" armature="0.05" />
        <geom type="capsule" fromto="-0.35 0.675 -4.133182947122317e-17 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
        <body name="link2" pos="1.15 0.0 0.0" quat="1.0 0.0 0.0 0.0">
          <inertial pos="-0.6 0.0 0.15" mass="200.0" fullinertia="6.0 23.0 23.0 0.0 0.0 0.0" />
          <joint name="a2" type="hinge" axis="0.0 0.0 1.0" pos="-1.15 0.0 0.0" range="-2.443460952792061 -0.08726646259971647" limited="true" armature="0.05" />
          <geom type="capsule" fromto="-1.15 0.0 0.0 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
          <body name="link3" pos="0.041 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
            <inertial pos="0.0 0.0 -0.15" mass="150.0" fullinertia="8.0 8.0 4.0 0.0 0.0 0.0" />
            <joint name="a3" type="hinge" axis="0.0 -1.0 6.123233995736766e-17" pos="-0.041 0.0 0.0" range="-2.0943951023931953 2.705260340591211" limited="true" armature="0.05" />
            <geom type="capsule" fromto="-0.041 0.0 0.0 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
            <body name="link4" pos="0.0 0.0 1.0" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
              <inertial pos="0.0 0.5 0.0" mass="60.0" fullinertia="5.0 0.5 5.0 0.0 0.0 0.0" />
              <joint name="a4" type="hinge" axis="0.0 1.0 6.123233995736766e-17" pos="0.0 -1.0 -6.123233995736766e-17" range="-6.1086523819801535 6.1086523819801535" limited="true" armature="0.05" />
              <geom type="capsule" fromto="0.0 -1.0 -6.123233995736766e-17 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
              <body name="link5" pos="0.0 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
                <inertial pos="0.0 0.0 0.05" mass="30.0" fullinertia="0.3 0.3 0.3 0.0 0.0 0.0" />
                <joint name="a5" type="hinge" axis="0.0 -1.0 6.123233995736766e-17" pos="0.0 0.0 0.0" range="-2.138028333693054 2.138028333693054" limited="true" armature="0.05" />
                <body name="link6" pos="0.0 0.0 0.24" quat="1.0 0.0 0.0 0.0">
                  <inertial pos="0.0 0.0 0.15" mass="200.0" fullinertia="6.0 6.0 4.0 0.0 0.0 0.0" />
                  <joint name="a6" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 -0.24" range="-6.1086523819801535 6.1086523819801535" limited="true" armature="0.05" />
                  <geom type="capsule" fromto="0.0 0.0 -0.24 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
                  <site name="tool" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0" size="0.01" />
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_a1" joint="a1" kp="2000.0" dampratio="1.0" />
    <position name="servo_a2" joint="a2" kp="2000.0" dampratio="1.0" />
    <position name="servo_a3" joint="a3" kp="2000.0" dampratio="1.0" />
    <position name="servo_a4" joint="a4" kp="2000.0" dampratio="1.0" />
    <position name="servo_a5" joint="a5" kp="2000.0" dampratio="1.0" />
    <position name="servo_a6" joint="a6" kp="2000.0" dampratio="1.0" />
  </actuator>
</mujoco>
