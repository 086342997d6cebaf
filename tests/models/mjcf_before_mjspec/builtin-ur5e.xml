<mujoco model="ur5e">
  <compiler angle="radian" autolimits="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="base" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <body name="link1" pos="0.0 0.0 0.1625" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
        <inertial pos="0.0 -0.02561 0.00193" mass="3.761" fullinertia="0.0102 0.0102 0.0067 0.0 0.0 0.0" />
        <joint name="shoulder_pan" type="hinge" axis="0.0 1.0 6.123233995736766e-17" pos="0.0 -0.1625 -9.950255243072246e-18" range="-6.283185307179586 6.283185307179586" limited="true" armature="0.05" />
        <geom type="capsule" fromto="0.0 -0.1625 -9.950255243072246e-18 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
        <body name="link2" pos="-0.425 0.0 0.0" quat="1.0 0.0 0.0 0.0">
          <inertial pos="0.2125 0.0 0.11336" mass="8.058" fullinertia="0.0145 0.1285 0.1285 0.0 0.0 0.0" />
          <joint name="shoulder_lift" type="hinge" axis="0.0 0.0 1.0" pos="0.425 0.0 0.0" range="-6.283185307179586 6.283185307179586" limited="true" armature="0.05" />
          <geom type="capsule" fromto="0.425 0.0 0.0 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
          <body name="link3" pos="-0.3922 0.0 0.0" quat="1.0 0.0 0.0 0.0">
            <inertial pos="0.15 0.0 0.0265" mass="2.846" fullinertia="0.0036 0.0382 0.0382 0.0 0.0 0.0" />
            <joint name="elbow" type="hinge" axis="0.0 0.0 1.0" pos="0.3922 0.0 0.0" range="-6.283185307179586 6.283185307179586" limited="true" armature="0.05" />
            <geom type="capsule" fromto="0.3922 0.0 0.0 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
            <body name="link4" pos="0.0 0.0 0.1333" quat="0.7071067811865476 0.7071067811865475 0.0 0.0">
              <inertial pos="0.0 -0.0018 0.01634" mass="1.37" fullinertia="0.002 0.002 0.002 0.0 0.0 0.0" />
              <joint name="wrist_1" type="hinge" axis="0.0 1.0 6.123233995736766e-17" pos="0.0 -0.1333 -8.162270916317109e-18" range="-6.283185307179586 6.283185307179586" limited="true" armature="0.05" />
              <geom type="capsule" fromto="0.0 -0.1333 -8.162270916317109e-18 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
              <body name="link5" pos="0.0 0.0 0.0997" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
                <inertial pos="0.0 0.0018 0.01634" mass="1.3" fullinertia="0.0019 0.0019 0.0019 0.0 0.0 0.0" />
                <joint name="wrist_2" type="hinge" axis="0.0 -1.0 6.123233995736766e-17" pos="0.0 0.0997 -6.1048642937495555e-18" range="-6.283185307179586 6.283185307179586" limited="true" armature="0.05" />
                <geom type="capsule" fromto="0.0 0.0997 -6.1048642937495555e-18 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
                <body name="link6" pos="0.0 0.0 0.0996" quat="1.0 0.0 0.0 0.0">
                  <inertial pos="0.0 0.0 -0.001159" mass="0.365" fullinertia="0.00025 0.00025 0.00025 0.0 0.0 0.0" />
                  <joint name="wrist_3" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 -0.0996" range="-6.283185307179586 6.283185307179586" limited="true" armature="0.05" />
                  <geom type="capsule" fromto="0.0 0.0 -0.0996 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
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
    <position name="servo_shoulder_pan" joint="shoulder_pan" kp="2000.0" dampratio="1.0" />
    <position name="servo_shoulder_lift" joint="shoulder_lift" kp="2000.0" dampratio="1.0" />
    <position name="servo_elbow" joint="elbow" kp="2000.0" dampratio="1.0" />
    <position name="servo_wrist_1" joint="wrist_1" kp="2000.0" dampratio="1.0" />
    <position name="servo_wrist_2" joint="wrist_2" kp="2000.0" dampratio="1.0" />
    <position name="servo_wrist_3" joint="wrist_3" kp="2000.0" dampratio="1.0" />
  </actuator>
</mujoco>
