<mujoco model="mjcf-mimic">
  <compiler angle="radian" autolimits="false" />
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81">
    <flag contact="disable" />
  </option>
  <worldbody>
    <body name="base" pos="0.0 0.0 0.0" quat="1.0 0.0 0.0 0.0">
      <body name="link1" pos="0.0 0.0 0.30000000000000004" quat="0.984807753012208 0.0 0.0 0.17364817766693033">
        <inertial pos="0.0 0.0 0.1" mass="2.0" fullinertia="0.020000000000000125 0.030000000000000183 0.025000000000000154 0.0010000000000000033 -0.0020000000000000135 0.0005000000000000012" />
        <joint name="j1" type="hinge" axis="0.0 0.0 1.0" pos="0.0 0.0 0.0" range="-1.5707963267948966 1.5707963267948966" limited="true" armature="0.05" />
        <geom type="capsule" fromto="0.0 0.0 -0.30000000000000004 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
        <body name="link2" pos="0.3 0.0 0.0" quat="0.9233805168766387 0.10259783520851541 0.20519567041703082 0.30779350562554625">
          <inertial pos="0.0 0.011764705882352944 0.0" mass="1.7" fullinertia="0.008438470588235296 0.006673764705882354 0.00212964705882353 0.0 0.0 0.0" />
          <joint name="j2" type="slide" axis="1.0 0.0 0.0" pos="0.0 0.0 0.01" range="-0.1 0.1" limited="true" armature="0.05" />
          <geom type="capsule" fromto="-0.21789473684210528 0.15789473684210525 -0.1326315789473684 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
          <body name="link3" pos="0.2 0.1 0.0" quat="0.9990482215818577 0.0 -0.043619387365336 0.0">
            <inertial pos="0.0 0.0 0.0" mass="0.7" fullinertia="0.00018666666666666666 0.0006766666666666669 0.0006766666666666669 0.0 0.0 0.0" />
            <joint name="j3" type="hinge" axis="0.0 1.0 0.0" pos="0.0 0.0 0.0" limited="false" armature="0.05" />
            <geom type="capsule" fromto="-0.19923893961834913 -0.1 0.017431148549531632 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
            <body name="link4" pos="0.1 0.0 0.0" quat="0.9982061371151435 0.0 0.05987075935432339 0.0">
              <inertial pos="0.0 0.0 0.0" mass="0.3" fullinertia="4.8e-05 4.8e-05 4.8e-05 0.0 0.0 0.0" />
              <joint name="j4" type="hinge" axis="0.0 1.0 0.0" pos="0.0 0.0 0.0" limited="false" armature="0.05" />
              <geom type="capsule" fromto="-0.09928309843486735 0.0 -0.0119526718842459 0 0 0" size="0.02" contype="0" conaffinity="0" mass="0" rgba="0.6 0.6 0.7 1" />
              <site name="tool" pos="0.1 0.0 0.0" quat="0.943714364147489 0.12767944069578063 0.14487812541736914 0.2685358227515692" size="0.01" />
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="servo_j1" joint="j1" kp="2000.0" dampratio="1.0" />
    <position name="servo_j2" joint="j2" kp="2000.0" dampratio="1.0" />
    <position name="servo_j3" joint="j3" kp="2000.0" dampratio="1.0" />
  </actuator>
  <equality>
    <joint joint1="j4" joint2="j3" polycoef="0 -0.8 0 0 0" solref="0.002 1" solimp="0.99 0.999 0.001" />
  </equality>
</mujoco>
