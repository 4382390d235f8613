<!--
  Bedroom and washroom, built to the numbers in sim/layout.py (tests/test_world_layout.py checks
  that they agree). World frame: x east, y north, z up, metres; floor z = 0.
  Collision: only the floor, the mattress, the bed frame and the toilet take contacts
  (conaffinity 1); walls, door frame, radiator and cistern are visual (the walk keeps clear of them).
-->
<mujoco model="rooms">
  <asset>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.62 0.55 0.47" rgb2="0.55 0.48 0.40"
             width="300" height="300"/>
    <material name="floor" texture="floor" texrepeat="8 8" reflectance="0.05"/>
    <material name="wall" rgba="0.86 0.86 0.82 1"/>
    <material name="wood" rgba="0.45 0.30 0.18 1"/>
    <material name="mattress" rgba="0.93 0.93 0.97 1"/>
    <material name="ceramic" rgba="0.97 0.97 0.97 1"/>
    <material name="metal" rgba="0.6 0.62 0.65 1"/>
  </asset>

  <default>
    <default class="room">
      <geom type="box" contype="0" conaffinity="0" group="0" condim="3" friction="0.9 0.02 0.002"/>
      <default class="furniture">
        <geom conaffinity="1"/>
      </default>
      <default class="soft">
        <!-- foam: a 30 ms contact time constant lets the mattress compress a few centimetres -->
        <geom conaffinity="1" solref="0.03 1" solimp="0.9 0.95 0.01"/>
      </default>
      <default class="wall">
        <geom material="wall" group="3"/>
      </default>
    </default>
  </default>

  <worldbody>
    <!-- A contact takes the larger friction of its two geoms: the humanoid's 0.9 governs, except
         where sim.perturb makes a foot slippery (a slip on a wet spot lowers that foot's). -->
    <geom name="floor" class="furniture" type="plane" size="0 0 0.05" material="floor"
          friction="0.05 0.02 0.002"/>

    <!-- Bed: centre (0, 0), 2.0 x 0.9 m, frame 0-0.30 m, mattress 0.30-0.50 m. -->
    <geom name="bed_frame" class="furniture" size="1.0 0.45 0.15" pos="0 0 0.15" material="wood"/>
    <geom name="mattress" class="soft" size="1.0 0.45 0.10" pos="0 0 0.40" material="mattress"/>
    <geom name="headboard" class="room" size="0.03 0.47 0.45" pos="-1.03 0 0.45" material="wood"/>
    <geom name="pillow" class="room" type="ellipsoid" size="0.18 0.30 0.05" pos="-0.78 0 0.50"
          material="mattress"/>

    <!-- Walls (height 2.4 m, 0.1 m thick, inner faces on the layout lines). -->
    <geom name="wall_bedroom_north" class="wall" size="2.15 0.05 1.2" pos="0.5 1.25 1.2"/>
    <geom name="wall_bedroom_west" class="wall" size="0.05 1.85 1.2" pos="-1.65 -0.6 1.2"/>
    <geom name="wall_east" class="wall" size="0.05 2.85 1.2" pos="2.65 -1.6 1.2"/>
    <geom name="wall_door_west" class="wall" size="1.45 0.05 1.2" pos="-0.15 -2.4 1.2"/>
    <geom name="wall_door_east" class="wall" size="0.25 0.05 1.2" pos="2.35 -2.4 1.2"/>
    <geom name="wall_door_lintel" class="wall" size="0.40 0.05 0.175" pos="1.7 -2.4 2.225"/>
    <geom name="wall_washroom_west" class="wall" size="0.05 1.05 1.2" pos="0.85 -3.4 1.2"/>
    <geom name="wall_washroom_south" class="wall" size="0.9 0.05 1.2" pos="1.75 -4.45 1.2"/>

    <!-- Toilet: seat top 0.42 m at (1.7, -3.85); cistern against the south wall. -->
    <geom name="toilet_bowl" class="furniture" type="cylinder" size="0.17 0.19" pos="1.7 -3.85 0.19"
          material="ceramic"/>
    <geom name="toilet_seat" class="furniture" type="cylinder" size="0.20 0.02" pos="1.7 -3.85 0.40"
          material="ceramic"/>
    <geom name="cistern" class="room" size="0.20 0.09 0.20" pos="1.7 -4.30 0.62" material="ceramic"/>
    <geom name="toilet_pipes" class="room" type="cylinder" size="0.03 0.10" pos="1.7 -4.30 0.25"
          material="metal"/>

    <!-- Radiator on the east wall of the bedroom. -->
    <geom name="radiator" class="room" size="0.05 0.40 0.30" pos="2.50 -1.6 0.45" material="metal"/>
  </worldbody>
</mujoco>
