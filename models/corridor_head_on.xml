<!-- Corridor, head-on: two robots swap ends of a corridor 300 m long and 100 m wide between two
     walls (inner faces at y = -50 and y = 50), robot 1 from (-180, 0) to (180, 0), robot 2
     the other way. To pass they must keep r_s = 30 m from each other and from both walls, which
     leaves 10 m of play. The robots are boxes 8 m x 4 m (their geoms robot_k_shape give their
     shapes; separations and clearances are between surfaces). Wind (0, 0.5) m/s.
     Conventions: models/README.md. -->
<mujoco model="corridor_head_on">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <numeric name="mtepp_safety_distance" data="30"/>
    <text name="mtepp_wind" data="constant:0,0.5"/>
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
    <geom name="ground" type="plane" size="220 100 0.1" pos="0 0 -2" rgba="0.92 0.92 0.9 1"/>

    <geom name="corridor_south" class="obstacle" type="box" size="150 5 10" pos="0 -55 0"/>
    <geom name="corridor_north" class="obstacle" type="box" size="150 5 10" pos="0 55 0"/>

    <site name="goal_1" pos="180 0 0" rgba="0.85 0.2 0.2 0.6"/>
    <site name="goal_2" pos="-180 0 0" rgba="0.2 0.45 0.85 0.6"/>
    <body name="robot_1" pos="-180 0 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1_shape" type="box" size="4 2 1" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="robot_2" pos="180 0 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2_shape" type="box" size="4 2 1" rgba="0.2 0.45 0.85 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="robot_1_ux" joint="robot_1_x"/>
    <motor name="robot_1_uy" joint="robot_1_y"/>
    <motor name="robot_2_ux" joint="robot_2_x"/>
    <motor name="robot_2_uy" joint="robot_2_y"/>
  </actuator>
</mujoco>
