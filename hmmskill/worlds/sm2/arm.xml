<mujoco model="sm2_oru_exchange">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep}" integrator="implicitfast"/>
  <custom><numeric name="release_angle" data="{release_angle}"/></custom>
  <!-- Only gripper-unit pairs collide: arm links and the truss are visual, which keeps
       contacts few and fast. Arm bodies are gravity-compensated as a servoed arm's
       controller would be; the unit is not, so the gripper carries its weight. -->
  <default>
    <geom contype="0" conaffinity="0" rgba="0.75 0.75 0.78 1"/>
    <joint armature="0.05"/>
    <default class="gripper"><geom contype="1" conaffinity="0" friction="0.5" rgba="0.3 0.3 0.35 1"/></default>
    <default class="oru"><geom contype="0" conaffinity="1" friction="0.5" rgba="0.85 0.65 0.2 1"/></default>
  </default>
  <worldbody>
    <light pos="0.3 -1 2" dir="-0.2 0.5 -1"/>
    <camera name="side" pos="1.3 -1.1 1.0" mode="targetbody" target="unit"/>
    <camera name="close" pos="0.9 -0.45 0.75" mode="targetbody" target="unit"/>
    <geom name="floor" type="plane" size="2 2 0.1" rgba="0.2 0.25 0.3 1"/>
    <geom name="truss" type="box" pos="0 0 0.40" size="0.05 0.6 0.05" rgba="0.5 0.5 0.55 1"/>
    <geom name="receptacle" type="box" pos="0.55 0 0.15" size="0.12 0.12 0.15" rgba="0.5 0.5 0.55 1"/>
    <body name="base" pos="0 0 0.45">
      <geom type="cylinder" pos="0 0 0.025" size="0.07 0.025"/>
      <body name="link1" pos="0 0 0.05" gravcomp="1">
        <joint name="j1" axis="0 0 1" range="-2.97 2.97"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.05"/>
        <body name="link2" pos="0 0 0.12" gravcomp="1">
          <joint name="j2" axis="0 1 0" range="-2.1 2.1"/>
          <geom type="sphere" size="0.055"/>
          <body name="link3" gravcomp="1">
            <joint name="j3" axis="0 0 1" range="-2.97 2.97"/>
            <geom type="capsule" fromto="0 0 0.04 0 0 0.36" size="0.045"/>
            <body name="link4" pos="0 0 0.40" gravcomp="1">
              <joint name="j4" axis="0 1 0" range="-2.6 2.6"/>
              <geom type="sphere" size="0.05"/>
              <body name="link5" gravcomp="1">
                <joint name="j5" axis="0 0 1" range="-2.97 2.97"/>
                <geom type="capsule" fromto="0 0 0.04 0 0 0.34" size="0.04"/>
                <body name="link6" pos="0 0 0.38" gravcomp="1">
                  <joint name="j6" axis="0 1 0" range="-2.1 2.1"/>
                  <geom type="sphere" size="0.04"/>
                  <body name="link7" gravcomp="1">
                    <joint name="j7" axis="0 0 1" range="-2.97 2.97"/>
                    <geom type="capsule" fromto="0 0 0 0 0 0.05" size="0.035"/>
                    <body name="palm" pos="0 0 0.07" gravcomp="1" childclass="gripper">
                      <geom name="palm" type="box" pos="0 0 -0.01" size="0.05 0.08 0.01"/>
                      <body name="driver" gravcomp="1">
                        <joint name="driver" axis="0 0 -1" limited="false" armature="0.002"/>
                        <geom name="blade" type="box" pos="0 0 0.0175" size="0.010 0.003 0.0175" friction="0.3"/>
                      </body>
                      <site name="tcp" pos="0 0 0.035" size="0.004"/>
                      <body name="jaw_left" pos="0 0.048 0" gravcomp="1">
                        <joint name="jaw_left" type="slide" axis="0 -1 0" range="0 {jaw_travel}" damping="200"/>
                        <geom type="box" pos="0 0.028 0.0465" size="0.01 0.005 0.0465"/>
                        <geom name="hook_left" type="box" pos="0 0.0115 0.088" size="0.01 0.0115 0.005"/>
                      </body>
                      <body name="jaw_right" pos="0 -0.048 0" gravcomp="1">
                        <joint name="jaw_right" type="slide" axis="0 1 0" range="0 {jaw_travel}" damping="200"/>
                        <geom type="box" pos="0 -0.028 0.0465" size="0.01 0.005 0.0465"/>
                        <geom name="hook_right" type="box" pos="0 -0.0115 0.088" size="0.01 0.0115 0.005"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="unit" pos="0.55 0 0.30" childclass="oru">
      <joint name="unit_lift" type="slide" axis="0 0 1" range="0 0.5" armature="0"/>
      <geom name="unit_box" type="box" pos="0 0 0.06" size="0.08 0.08 0.06" mass="1.5"/>
      <geom name="post" type="cylinder" pos="0 0 0.145" size="0.012 0.025" mass="0.05"/>
      <geom name="cap" type="box" pos="0 0 0.178" size="0.035 0.035 0.008" mass="0.05"/>
      <body name="screw" pos="0 0 0.186">
        <joint name="screw" axis="0 0 1" limited="false" armature="0.0005" damping="0.01" frictionloss="0.02"/>
        <geom type="cylinder" pos="0 0 0.004" size="0.015 0.004" mass="0.01" rgba="0.6 0.6 0.65 1"/>
        <geom name="lug_a" type="box" pos="0 0.010 0.024" size="0.012 0.004 0.016" mass="0.005" rgba="0.6 0.6 0.65 1"/>
        <geom name="lug_b" type="box" pos="0 -0.010 0.024" size="0.012 0.004 0.016" mass="0.005" rgba="0.6 0.6 0.65 1"/>
      </body>
    </body>
  </worldbody>
  <equality>
    <joint name="hold_down" joint1="unit_lift" polycoef="0 0 0 0 0" solref="0.004 1" solimp="0.99 0.999 0.001"/>
  </equality>
  <sensor>
    <framelinvel name="tcp_velocity" objtype="site" objname="tcp"/>
  </sensor>
  <actuator>
{arm_actuators}
    <position name="jaw_left" joint="jaw_left" kp="2000" ctrlrange="0 {jaw_travel}" forcerange="-10 10"/>
    <position name="jaw_right" joint="jaw_right" kp="2000" ctrlrange="0 {jaw_travel}" forcerange="-10 10"/>
    <velocity name="driver" joint="driver" kv="1.0" forcerange="-2 2"/>
  </actuator>
</mujoco>
