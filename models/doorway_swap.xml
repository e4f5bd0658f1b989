<!-- Doorway swap: two groups of four robots exchange sides through one doorway. A wall along
     x = 0 (10 m thick) leaves a single gap 80 m wide (r_s = 30 m, so at most 3 r_s) centred at
     y = 0; robots 1-4 go from x = -150 to x = 150, robots 5-8 the other way, at y = -90, -30, 30, 90.
     Only one robot fits through the gap at a time (r_s from each jamb). Wind (0.5, 0) m/s.
     Conventions: models/README.md. -->
<mujoco model="doorway_swap">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <numeric name="mtepp_safety_distance" data="30"/>
    <text name="mtepp_wind" data="constant:0.5,0"/>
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
    <geom name="ground" type="plane" size="200 200 0.1" pos="0 0 -2" rgba="0.92 0.92 0.9 1"/>

    <geom name="wall_south" class="obstacle" type="box" size="5 120 10" pos="0 -160 0"/>
    <geom name="wall_north" class="obstacle" type="box" size="5 120 10" pos="0 160 0"/>

    <site name="goal_1" pos="150 -90 0" rgba="0.85 0.2 0.2 0.6"/>
    <site name="goal_2" pos="150 -30 0" rgba="0.2 0.45 0.85 0.6"/>
    <site name="goal_3" pos="150 30 0" rgba="0.2 0.65 0.3 0.6"/>
    <site name="goal_4" pos="150 90 0" rgba="0.85 0.6 0.1 0.6"/>
    <site name="goal_5" pos="-150 -90 0" rgba="0.55 0.3 0.75 0.6"/>
    <site name="goal_6" pos="-150 -30 0" rgba="0.1 0.65 0.7 0.6"/>
    <site name="goal_7" pos="-150 30 0" rgba="0.6 0.4 0.2 0.6"/>
    <site name="goal_8" pos="-150 90 0" rgba="0.4 0.4 0.4 0.6"/>
    <body name="robot_1" pos="-150 -90 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="robot_2" pos="-150 -30 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2" rgba="0.2 0.45 0.85 1"/>
    </body>
    <body name="robot_3" pos="-150 30 0">
      <joint name="robot_3_x" axis="1 0 0"/>
      <joint name="robot_3_y" axis="0 1 0"/>
      <geom name="robot_3" rgba="0.2 0.65 0.3 1"/>
    </body>
    <body name="robot_4" pos="-150 90 0">
      <joint name="robot_4_x" axis="1 0 0"/>
      <joint name="robot_4_y" axis="0 1 0"/>
      <geom name="robot_4" rgba="0.85 0.6 0.1 1"/>
    </body>
    <body name="robot_5" pos="150 -90 0">
      <joint name="robot_5_x" axis="1 0 0"/>
      <joint name="robot_5_y" axis="0 1 0"/>
      <geom name="robot_5" rgba="0.55 0.3 0.75 1"/>
    </body>
    <body name="robot_6" pos="150 -30 0">
      <joint name="robot_6_x" axis="1 0 0"/>
      <joint name="robot_6_y" axis="0 1 0"/>
      <geom name="robot_6" rgba="0.1 0.65 0.7 1"/>
    </body>
    <body name="robot_7" pos="150 30 0">
      <joint name="robot_7_x" axis="1 0 0"/>
      <joint name="robot_7_y" axis="0 1 0"/>
      <geom name="robot_7" rgba="0.6 0.4 0.2 1"/>
    </body>
    <body name="robot_8" pos="150 90 0">
      <joint name="robot_8_x" axis="1 0 0"/>
      <joint name="robot_8_y" axis="0 1 0"/>
      <geom name="robot_8" rgba="0.4 0.4 0.4 1"/>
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
    <motor name="robot_7_ux" joint="robot_7_x"/>
    <motor name="robot_7_uy" joint="robot_7_y"/>
    <motor name="robot_8_ux" joint="robot_8_x"/>
    <motor name="robot_8_uy" joint="robot_8_y"/>
  </actuator>
</mujoco>
