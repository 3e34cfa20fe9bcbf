<!-- One Slocum glider in the ocean: seabed, light and a water look (fog and haze). -->
<mujoco model="slocum scene">
  <include file="slocum.xml"/>

  <statistic center="0 0 -10" extent="4"/>

  <visual>
    <headlight diffuse="0.35 0.4 0.45" ambient="0.15 0.25 0.3" specular="0 0 0"/>
    <rgba haze="0.05 0.3 0.4 1" fog="0.03 0.22 0.32 1"/>
    <map fogstart="1" fogend="8"/>
    <global azimuth="140" elevation="-15"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.1 0.45 0.6" rgb2="0 0.05 0.1"
             width="512" height="3072"/>
    <texture name="sand" type="2d" builtin="flat" mark="random" random="0.15"
             rgb1="0.55 0.5 0.38" markrgb="0.7 0.65 0.5" width="512" height="512"/>
    <material name="seabed" texture="sand" texrepeat="20 20" reflectance="0"/>
    <material name="sea_surface" rgba="0.3 0.6 0.7 0.25"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 10" dir="0 0 -1" directional="true" diffuse="0.45 0.55 0.6"/>
    <geom name="seabed" type="plane" size="0 0 1" pos="0 0 -30" material="seabed"
          contype="0" conaffinity="1" friction="0.8 0.01 0.001"/>
    <geom name="sea_surface" type="plane" size="0 0 1" pos="0 0 0" material="sea_surface"
          contype="0" conaffinity="0" group="1"/>
  </worldbody>
</mujoco>
