<!-- Cluttered field: six robots on a circle of radius 180 m, each to the opposite point, through
     20 static obstacles (boxes and ellipsoids turned about z, upright cylinders, spheres, capsules
     lying flat) placed at random (seed 20261216) in the 280 m square around the centre, at least
     2 r_s apart. r_s = 10 m. Wind (1, -0.5) m/s.
     Conventions: models/README.md. -->
<mujoco model="cluttered_field">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <numeric name="mtepp_safety_distance" data="10"/>
    <text name="mtepp_wind" data="constant:1,-0.5"/>
  </custom>

  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
    <site type="cylinder" size="1.5 0.05" group="1"/>
    <default class="obstacle">
      <geom rgba="0.45 0.42 0.38 1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 400" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="210 210 0.1" pos="0 0 -2" rgba="0.92 0.92 0.9 1"/>

    <geom name="obstacle_1" class="obstacle" type="box" size="11.9 5.9 10" pos="10.5 -126.8 0" euler="0 0 102"/>
    <geom name="obstacle_2" class="obstacle" type="cylinder" size="7.4 10" pos="-81.8 40.1 0"/>
    <geom name="obstacle_3" class="obstacle" type="capsule" size="5.6 5.6" pos="-106.2 -58.4 0" zaxis="0.9956 0.0942 0"/>
    <geom name="obstacle_4" class="obstacle" type="sphere" size="11.8" pos="90.6 20.7 0"/>
    <geom name="obstacle_5" class="obstacle" type="ellipsoid" size="6.8 2.4 8" pos="18.0 136.3 0" euler="0 0 19"/>
    <geom name="obstacle_6" class="obstacle" type="box" size="7.4 3.7 10" pos="-131.1 0.6 0" euler="0 0 119"/>
    <geom name="obstacle_7" class="obstacle" type="cylinder" size="8.3 10" pos="47.2 101.3 0"/>
    <geom name="obstacle_8" class="obstacle" type="capsule" size="2.7 2.7" pos="-113.3 -115.6 0" zaxis="0.7223 0.6915 0"/>
    <geom name="obstacle_9" class="obstacle" type="sphere" size="6.9" pos="36.7 -35.1 0"/>
    <geom name="obstacle_10" class="obstacle" type="ellipsoid" size="8.7 3.1 8" pos="-76.5 92.4 0" euler="0 0 136"/>
    <geom name="obstacle_11" class="obstacle" type="box" size="9.5 4.7 10" pos="119.8 -22.5 0" euler="0 0 179"/>
    <geom name="obstacle_12" class="obstacle" type="cylinder" size="4.5 10" pos="69.7 60.8 0"/>
    <geom name="obstacle_13" class="obstacle" type="capsule" size="5.3 5.3" pos="-59.6 -114.1 0" zaxis="0.1518 0.9884 0"/>
    <geom name="obstacle_14" class="obstacle" type="sphere" size="6.3" pos="-23.7 35.4 0"/>
    <geom name="obstacle_15" class="obstacle" type="ellipsoid" size="12.8 4.6 8" pos="106.8 114.5 0" euler="0 0 20"/>
    <geom name="obstacle_16" class="obstacle" type="box" size="4.4 2.2 10" pos="72.5 -131.4 0" euler="0 0 119"/>
    <geom name="obstacle_17" class="obstacle" type="cylinder" size="6.2 10" pos="-39.6 113.5 0"/>
    <geom name="obstacle_18" class="obstacle" type="capsule" size="3.4 3.4" pos="13.6 70.4 0" zaxis="0.3697 0.9291 0"/>
    <geom name="obstacle_19" class="obstacle" type="sphere" size="9.8" pos="21.5 15.3 0"/>
    <geom name="obstacle_20" class="obstacle" type="ellipsoid" size="7.7 2.8 8" pos="-39.4 -4.3 0" euler="0 0 146"/>

    <site name="goal_1" pos="-155.885 -90 0" rgba="0.85 0.2 0.2 0.6"/>
    <site name="goal_2" pos="-1.10218e-14 -180 0" rgba="0.2 0.45 0.85 0.6"/>
    <site name="goal_3" pos="155.885 -90 0" rgba="0.2 0.65 0.3 0.6"/>
    <site name="goal_4" pos="155.885 90 0" rgba="0.85 0.6 0.1 0.6"/>
    <site name="goal_5" pos="3.30655e-14 180 0" rgba="0.55 0.3 0.75 0.6"/>
    <site name="goal_6" pos="-155.885 90 0" rgba="0.1 0.65 0.7 0.6"/>
    <body name="robot_1" pos="155.885 90 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="robot_2" pos="1.10218e-14 180 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2" rgba="0.2 0.45 0.85 1"/>
    </body>
    <body name="robot_3" pos="-155.885 90 0">
      <joint name="robot_3_x" axis="1 0 0"/>
      <joint name="robot_3_y" axis="0 1 0"/>
      <geom name="robot_3" rgba="0.2 0.65 0.3 1"/>
    </body>
    <body name="robot_4" pos="-155.885 -90 0">
      <joint name="robot_4_x" axis="1 0 0"/>
      <joint name="robot_4_y" axis="0 1 0"/>
      <geom name="robot_4" rgba="0.85 0.6 0.1 1"/>
    </body>
    <body name="robot_5" pos="-3.30655e-14 -180 0">
      <joint name="robot_5_x" axis="1 0 0"/>
      <joint name="robot_5_y" axis="0 1 0"/>
      <geom name="robot_5" rgba="0.55 0.3 0.75 1"/>
    </body>
    <body name="robot_6" pos="155.885 -90 0">
      <joint name="robot_6_x" axis="1 0 0"/>
      <joint name="robot_6_y" axis="0 1 0"/>
      <geom name="robot_6" rgba="0.1 0.65 0.7 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="robot_1_ux" joint="robot_1_x"/>
    <motor name="robot_1_uy" joint="robot_1_y"/>
    <motor name="robot_2_ux" joint="robot_2_x"/>
    <motor name="robot_2_uy" joint="robot_2_y"/>
    <motor name="robot_3_ux" joint="robot_3_x"/>
    <motor name="robot_3_uy" joint="robot_3_y"/>
    <motor name="robot_4_ux" joint="robot_4_x"/>
    <motor name="robot_4_uy" joint="robot_4_y"/>
    <motor name="robot_5_ux" joint="robot_5_x"/>
    <motor name="robot_5_uy" joint="robot_5_y"/>
    <motor name="robot_6_ux" joint="robot_6_x"/>
    <motor name="robot_6_uy" joint="robot_6_y"/>
  </actuator>
</mujoco>
