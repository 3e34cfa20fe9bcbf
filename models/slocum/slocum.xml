<!--
  Slocum-class underwater glider (Teledyne Webb G2 proportions), vehicle only.

  Body frame: x forward, y to port, z up; origin at the centre of buoyancy (site "cb").
  MuJoCo computes no buoyancy and no glider hydrodynamics: uuvsim.hydrodynamics applies them
  (built-in fluid forces stay off, density="0"). Parameters and sources: README.md.
-->
<mujoco model="slocum">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.02" integrator="implicitfast" density="0" viscosity="0"/>

  <default>
    <default class="slocum">
      <geom contype="0" conaffinity="0" group="2"/>
      <site group="4" size="0.01"/>
      <default class="hull">
        <geom material="hull_yellow"/>
      </default>
      <default class="surface">
        <geom type="box" material="wing_grey"/>
      </default>
      <default class="collision">
        <!-- Hull collides with the seabed (conaffinity 1) but not with other gliders. -->
        <geom contype="1" conaffinity="0" group="3" type="capsule" rgba="0.8 0.2 0.2 0.3"/>
      </default>
      <default class="battery">
        <!-- Pitch battery on a lead screw: travel +-25 mm. The screw is not back-drivable, so
             the servo is stiff (gravity moves it < 1 mm), and the armature stands for the
             motor's reflected inertia, which keeps it stable at a 0.05 s time step. -->
        <joint type="slide" axis="1 0 0" range="-0.025 0.025" armature="200"/>
        <position kp="1e5" kv="9000" ctrlrange="-0.025 0.025" forcerange="-1000 1000"/>
      </default>
      <default class="rudder">
        <!-- Axis -z: a positive rudder angle turns the glider to port (heading increases). -->
        <joint type="hinge" axis="0 0 -1" range="-0.45 0.45" armature="0.05"/>
        <position kp="5" kv="1" ctrlrange="-0.45 0.45" forcerange="-5 5"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="hull_yellow" rgba="0.95 0.78 0.1 1" specular="0.4" shininess="0.5"/>
    <material name="wing_grey" rgba="0.2 0.2 0.22 1"/>
    <material name="battery_grey" rgba="0.35 0.35 0.4 1"/>
  </asset>

  <worldbody>
    <body name="glider" childclass="slocum" pos="0 0 -10">
      <freejoint name="root"/>
      <!-- Hull, pump, electronics and ballast: 44.8 kg. CG 6 mm below the CB, aft of it so
           that the whole vehicle's CG lies under the CB with the battery centred. -->
      <inertial pos="-0.03632 0 -0.0055" mass="44.8" diaginertia="0.30 7.0 7.0"/>
      <geom name="hull" class="hull" type="cylinder" fromto="-0.55 0 0 0.45 0 0" size="0.11"/>
      <geom name="nose" class="hull" type="ellipsoid" pos="0.45 0 0" size="0.2 0.11 0.11"/>
      <geom name="tail" class="hull" type="ellipsoid" pos="-0.55 0 0" size="0.30 0.11 0.11"/>
      <geom name="wing_port" class="surface" pos="-0.316 0.320 0" euler="0 0 0.7505"
            size="0.06 0.287 0.004"/>
      <geom name="wing_starboard" class="surface" pos="-0.316 -0.320 0" euler="0 0 -0.7505"
            size="0.06 0.287 0.004"/>
      <geom name="fin" class="surface" pos="-0.78 0 0.13" size="0.05 0.004 0.07"/>
      <geom name="hull_collision" class="collision" fromto="-0.72 0 0 0.56 0 0" size="0.11"/>

      <site name="cb" pos="0 0 0"/>
      <site name="pump" pos="0.50 0 0"/>
      <site name="wing_ac" pos="-0.30 0 0"/>
      <site name="fin_ac" pos="-0.82 0 0.13"/>
      <site name="imu" pos="0 0 0"/>
      <site name="pressure" pos="0.60 0 -0.05"/>
      <site name="dvl" pos="0.30 0 -0.11"/>
      <site name="altimeter" pos="0.55 0 -0.09" zaxis="0 0 -1"/>
      <site name="gps" pos="-0.80 0 0.21"/>
      <site name="modem" pos="-0.45 0 0.11"/>

      <body name="battery" pos="0.20 0 -0.012">
        <joint name="battery" class="battery"/>
        <inertial pos="0 0 0" mass="9.0" diaginertia="0.03 0.08 0.08"/>
        <geom name="battery" type="cylinder" fromto="-0.12 0 0 0.12 0 0" size="0.07"
              material="battery_grey" group="1"/>
      </body>

      <body name="rudder" pos="-0.83 0 0.13">
        <joint name="rudder" class="rudder"/>
        <inertial pos="-0.035 0 0" mass="0.2" diaginertia="1e-4 1e-4 1e-4"/>
        <geom name="rudder" class="surface" pos="-0.035 0 0" size="0.035 0.003 0.065"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="battery" class="battery" joint="battery"/>
    <position name="rudder" class="rudder" joint="rudder"/>
  </actuator>

  <sensor>
    <accelerometer name="imu_accel" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <magnetometer name="compass" site="imu"/>
    <framepos name="pressure_pos" objtype="site" objname="pressure"/>
    <velocimeter name="dvl_velocity" site="dvl"/>
    <rangefinder name="altimeter" site="altimeter" cutoff="100"/>
    <framepos name="gps_pos" objtype="site" objname="gps"/>
    <jointpos name="battery_pos" joint="battery"/>
    <jointpos name="rudder_angle" joint="rudder"/>
  </sensor>

  <keyframe>
    <!-- At 10 m depth, level, battery centred, rudder straight (neutral at zero pump volume). -->
    <key name="neutral_trim" qpos="0 0 -10 1 0 0 0 0 0" ctrl="0 0"/>
  </keyframe>
</mujoco>
