<!--
  Humanoid upper body with legs, built for a 1.75 m, 62 kg reference participant.
  sim/world.py scales it per participant with mujoco.MjSpec (lengths by height, masses by the
  de Leva 1996 segment mass fractions); see models/README.md for every number's source.

  Frames at qpos0: standing upright facing +x (x anterior, y left, z up). The pelvis origin is
  the midpoint of the hip joint centres. Joint angle sign conventions (positive direction):
    lumbar_rotation (z) turns the trunk to the left, lumbar_flexion (y) bends it forward,
    lumbar_lateral (x) tilts it to the right; so thorax-from-pelvis = Rz Ry Rx of those three.
    hip/shoulder/elbow flexion and ankle dorsiflexion: forward/up; knee flexion: shank backward;
    abduction: away from the midline.
  The pelvis is driven kinematically: a free joint welded softly to the mocap body
  `pelvis_target`. Everything above and below it is driven by compliant position actuators.
-->
<mujoco model="humanoid">
  <default>
    <default class="humanoid">
      <joint type="hinge" damping="1" armature="0.02" limited="true"/>
      <position inheritrange="1"/>
      <geom type="capsule" contype="0" conaffinity="0" condim="3" friction="0.9 0.02 0.002"
            rgba="0.85 0.68 0.55 1" group="1"/>
      <site group="4" rgba="0.9 0.1 0.1 1"/>
      <!-- Geoms that touch the furniture or the floor: contype 1 meets the rooms' conaffinity 1. -->
      <default class="body_contact">
        <geom contype="1" conaffinity="0"/>
      </default>
      <default class="cloth">
        <geom rgba="0.25 0.38 0.62 1"/>
      </default>
      <default class="trunk_joint">
        <joint damping="5"/>
        <position kp="1500" kv="120"/>
      </default>
      <default class="neck_joint">
        <position kp="120" kv="8"/>
      </default>
      <default class="arm_joint">
        <position kp="120" kv="8"/>
      </default>
      <default class="leg_joint">
        <position kp="900" kv="40"/>
      </default>
      <default class="ankle_joint">
        <position kp="250" kv="10"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="pelvis" pos="0 0 0.9275" childclass="humanoid">
      <freejoint name="root"/>
      <geom name="pelvis" class="body_contact" type="ellipsoid" size="0.10 0.16 0.09"
            pos="-0.01 0 0.02" mass="5.4" rgba="0.25 0.38 0.62 1"/>
      <geom name="abdomen" type="ellipsoid" size="0.10 0.145 0.10" pos="0 0 0.12" mass="1.53"
            rgba="0.25 0.38 0.62 1"/>
      <body name="thorax" pos="0 0 0.175">
        <joint name="lumbar_rotation" class="trunk_joint" axis="0 0 1" range="-45 45"/>
        <joint name="lumbar_flexion" class="trunk_joint" axis="0 1 0" range="-30 90"/>
        <joint name="lumbar_lateral" class="trunk_joint" axis="1 0 0" range="-35 35"/>
        <geom name="thorax" class="body_contact" type="ellipsoid" size="0.105 0.155 0.20"
              pos="0 0 0.17" mass="20.0" rgba="0.30 0.55 0.75 1"/>
        <!-- The chest IMU, on the sternum, l_b = 0.20 m above the lumbar joint (Table I). -->
        <site name="imu" type="box" size="0.02 0.015 0.005" pos="0.105 0 0.20"/>
        <body name="head" pos="0 0 0.35">
          <joint name="neck_flexion" class="neck_joint" axis="0 1 0" range="-50 70"/>
          <geom name="neck" fromto="0 0 0 0 0 0.08" size="0.05" mass="0.5"/>
          <geom name="head" class="body_contact" type="sphere" size="0.105" pos="0.01 0 0.175"
                mass="3.8"/>
          <geom name="nose" type="sphere" size="0.02" pos="0.115 0 0.17" mass="0.0001"/>
        </body>
        <body name="left_upper_arm" pos="0 0.185 0.30">
          <joint name="left_shoulder_flexion" class="arm_joint" axis="0 -1 0" range="-60 170"/>
          <joint name="left_shoulder_abduction" class="arm_joint" axis="1 0 0" range="-20 120"/>
          <geom name="left_upper_arm" class="cloth" fromto="0 0 0 0 0 -0.30" size="0.045" mass="1.68"/>
          <body name="left_forearm" pos="0 0 -0.3255">
            <joint name="left_elbow" class="arm_joint" axis="0 -1 0" range="0 150"/>
            <geom name="left_forearm" fromto="0 0 0 0 0 -0.23" size="0.036" mass="1.0"/>
            <geom name="left_hand" type="ellipsoid" size="0.02 0.04 0.07" pos="0 0 -0.32" mass="0.38"/>
          </body>
        </body>
        <body name="right_upper_arm" pos="0 -0.185 0.30">
          <joint name="right_shoulder_flexion" class="arm_joint" axis="0 -1 0" range="-60 170"/>
          <joint name="right_shoulder_abduction" class="arm_joint" axis="-1 0 0" range="-20 120"/>
          <geom name="right_upper_arm" class="cloth" fromto="0 0 0 0 0 -0.30" size="0.045" mass="1.68"/>
          <body name="right_forearm" pos="0 0 -0.3255">
            <joint name="right_elbow" class="arm_joint" axis="0 -1 0" range="0 150"/>
            <geom name="right_forearm" fromto="0 0 0 0 0 -0.23" size="0.036" mass="1.0"/>
            <geom name="right_hand" type="ellipsoid" size="0.02 0.04 0.07" pos="0 0 -0.32" mass="0.38"/>
          </body>
        </body>
      </body>
      <body name="left_thigh" pos="0 0.085 0">
        <joint name="left_hip_flexion" class="leg_joint" axis="0 -1 0" range="-30 130"/>
        <joint name="left_hip_abduction" class="leg_joint" axis="1 0 0" range="-30 45"/>
        <geom name="left_thigh" class="body_contact" fromto="0 0 0 0 0 -0.39" size="0.075"
              mass="8.78" rgba="0.25 0.38 0.62 1"/>
        <body name="left_shank" pos="0 0 -0.42875">
          <joint name="left_knee" class="leg_joint" axis="0 1 0" range="0 150"/>
          <geom name="left_shank" class="body_contact" fromto="0 0 0 0 0 -0.38" size="0.05"
                mass="2.68" rgba="0.25 0.38 0.62 1"/>
          <body name="left_foot" pos="0 0 -0.4305">
            <joint name="left_ankle" class="ankle_joint" axis="0 -1 0" range="-45 30"/>
            <geom name="left_foot" class="body_contact" type="box" size="0.133 0.048 0.030"
                  pos="0.063 0 -0.03825" mass="0.85" rgba="0.2 0.2 0.2 1"/>
          </body>
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.085 0">
        <joint name="right_hip_flexion" class="leg_joint" axis="0 -1 0" range="-30 130"/>
        <joint name="right_hip_abduction" class="leg_joint" axis="-1 0 0" range="-30 45"/>
        <geom name="right_thigh" class="body_contact" fromto="0 0 0 0 0 -0.39" size="0.075"
              mass="8.78" rgba="0.25 0.38 0.62 1"/>
        <body name="right_shank" pos="0 0 -0.42875">
          <joint name="right_knee" class="leg_joint" axis="0 1 0" range="0 150"/>
          <geom name="right_shank" class="body_contact" fromto="0 0 0 0 0 -0.38" size="0.05"
                mass="2.68" rgba="0.25 0.38 0.62 1"/>
          <body name="right_foot" pos="0 0 -0.4305">
            <joint name="right_ankle" class="ankle_joint" axis="0 -1 0" range="-45 30"/>
            <geom name="right_foot" class="body_contact" type="box" size="0.133 0.048 0.030"
                  pos="0.063 0 -0.03825" mass="0.85" rgba="0.2 0.2 0.2 1"/>
          </body>
        </body>
      </body>
    </body>
    <body name="pelvis_target" mocap="true" pos="0 0 0.9275"/>
  </worldbody>

  <equality>
    <!-- The scripted pelvis path: a soft weld to the mocap body (time constant 20 ms). -->
    <weld name="pelvis_drive" body1="pelvis" body2="pelvis_target" relpose="0 0 0 1 0 0 0"
          solref="0.02 1"/>
  </equality>

  <actuator>
    <position name="lumbar_rotation" joint="lumbar_rotation" class="trunk_joint"/>
    <position name="lumbar_flexion" joint="lumbar_flexion" class="trunk_joint"/>
    <position name="lumbar_lateral" joint="lumbar_lateral" class="trunk_joint"/>
    <position name="neck_flexion" joint="neck_flexion" class="neck_joint"/>
    <position name="left_shoulder_flexion" joint="left_shoulder_flexion" class="arm_joint"/>
    <position name="left_shoulder_abduction" joint="left_shoulder_abduction" class="arm_joint"/>
    <position name="left_elbow" joint="left_elbow" class="arm_joint"/>
    <position name="right_shoulder_flexion" joint="right_shoulder_flexion" class="arm_joint"/>
    <position name="right_shoulder_abduction" joint="right_shoulder_abduction" class="arm_joint"/>
    <position name="right_elbow" joint="right_elbow" class="arm_joint"/>
    <position name="left_hip_flexion" joint="left_hip_flexion" class="leg_joint"/>
    <position name="left_hip_abduction" joint="left_hip_abduction" class="leg_joint"/>
    <position name="left_knee" joint="left_knee" class="leg_joint"/>
    <position name="left_ankle" joint="left_ankle" class="ankle_joint"/>
    <position name="right_hip_flexion" joint="right_hip_flexion" class="leg_joint"/>
    <position name="right_hip_abduction" joint="right_hip_abduction" class="leg_joint"/>
    <position name="right_knee" joint="right_knee" class="leg_joint"/>
    <position name="right_ankle" joint="right_ankle" class="ankle_joint"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
    <magnetometer name="imu_mag" site="imu"/>
    <framepos name="imu_pos" objtype="site" objname="imu"/>
  </sensor>
</mujoco>
