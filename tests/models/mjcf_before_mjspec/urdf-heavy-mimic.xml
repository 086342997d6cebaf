<mujoco model="heavy-mimic">
  <compiler angle="radian" autolimits="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="base" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <body name="link1" pos="0.0 0.0 0.675" quat="1.0 0.0 0.0 0.0">
        <inertial pos="0.0 0.0 0.2" mass="400.0" fullinertia="39.22728875141907 40.831026694007356 39.941684554573584 1.2237278911355276 0.21939484396058592 -0.24251100056432617" />
        <joint name="j1" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" limited="false" armature="0.05" />
        <geom type="capsule" fromto="0.0 0.0 -0.675 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
        <body name="link2" pos="0.35 0.0 0.0" quat="0.7071067811865476 -0.7071067811865475 0.0 0.0">
          <inertial pos="0.5 0.0 0.0" mass="200.0" fullinertia="23.000000000000004 23.0 23.000000000000004 4.476313698521617e-16 5.965710474808003e-16 -1.5615495165394804e-16" />
          <joint name="j2" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-2.4 10000000000.0" limited="true" armature="0.05" />
          <geom type="capsule" fromto="-0.35 0.0 0.0 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
          <body name="link3" pos="1.15 0.0 0.0" quat="0.9937606691655043 0.00498959122946198 0.04972948160146044 0.09970865087213879">
            <inertial pos="0.3769230769230769 0.007692307692307693 0.0038461538461538464" mass="162.5" fullinertia="8.444230769230769 9.367307692307692 9.453846153846156 0.34615384615384615 0.1730769230769234 -0.057692307692307765" />
            <joint name="j3" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" limited="false" armature="0.05" />
            <geom type="capsule" fromto="-1.1214458762820882 0.22732833340219644 -0.11480842914385236 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
            <body name="link4" pos="0.4 0.0 0.05" quat="1.0 0.0 0.0 0.0">
              <inertial pos="0.0 0.0 0.1" mass="25.0" fullinertia="0.5 0.5 0.5000000000000001 -6.508713967655511e-18 1.6045773326138916e-17 -4.0167821651229044e-18" />
              <joint name="j4" type="slide" axis="1.0 0.0 0.0" pos="0.0 0.0 0.0" range="0.0 0.4" limited="true" armature="0.05" />
              <geom type="capsule" fromto="-0.4 0.0 -0.05 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
              <body name="link5" pos="0.0 0.0 0.2" quat="0.981856172866081 0.15343930202422257 -0.09115754934299071 0.06407134770607115">
                <inertial pos="0.0 0.0 0.05000000000000001" mass="3.0" fullinertia="0.009999999999999998 0.010000000000000002 0.010000000000000002 1.8502707985299493e-20 3.318018088369715e-19 5.621998966033568e-20" />
                <joint name="j5" type="hinge" axis="0.6 0.0 0.8" pos="0.0 0.0 0.0" range="-3.0 3.0" limited="true" armature="0.05" />
                <geom type="capsule" fromto="-0.03973386615901225 -0.05792589552510311 -0.18725867271683985 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
                <site name="tool" pos="0.05 0.02 0.15" quat="1.0 0.0 0.0 0.0" size="0.01" />
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_j1" joint="j1" kp="2000.0" dampratio="1.0" />
    <position name="servo_j2" joint="j2" kp="2000.0" dampratio="1.0" />
    <position name="servo_j4" joint="j4" kp="2000.0" dampratio="1.0" />
    <position name="servo_j5" joint="j5" kp="2000.0" dampratio="1.0" />
  </actuator>
  <equality>
    <joint joint1="j3" joint2="j2" polycoef="0 -0.5 0 0 0" solref="0.002 1" solimp="0.99 0.999 0.001" />
  </equality>
</mujoco>
