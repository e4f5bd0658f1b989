<!-- Four robots whose straight paths cross at one point: starts on a circle of radius 141.421 m
     (100 sqrt 2) around the origin at 0, 45, 90 and 135 degrees, each going to the antipodal point,
     so the four straight lines meet at the origin and, at equal speeds, all four robots would reach
     it at the same time. Adjacent starts (and goals) are 108 m apart. Wind (1.5, -1) m/s,
     |u| <= 1 m/s^2, r_s = 30 m. Tests: a crossing with no head-on pair (issue 4's "four robots
     crossing at one point"). Conventions: models/README.md. -->
<mujoco model="four_robot_crossing">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <numeric name="mtepp_rho" data="1"/>
    <numeric name="mtepp_beta" data="1"/>
    <numeric name="mtepp_safety_distance" data="30"/>
    <numeric name="mtepp_repulsor_kappa" data="0.95 0.2"/>
    <numeric name="mtepp_repulsor_delta" data="1"/>
    <numeric name="mtepp_energy_weight" data="1"/>
    <text name="mtepp_wind" data="constant:1.5,-1"/>
  </custom>

  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
    <site type="cylinder" size="1.5 0.05" group="1"/>
  </default>

  <worldbody>
    <light pos="0 0 300" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="180 180 0.1" pos="0 0 -2" rgba="0.92 0.92 0.9 1"/>

    <site name="goal_1" pos="-141.421 0 0" rgba="0.85 0.2 0.2 0.6"/>
    <site name="goal_2" pos="-100 -100 0" rgba="0.2 0.45 0.85 0.6"/>
    <site name="goal_3" pos="0 -141.421 0" rgba="0.2 0.65 0.3 0.6"/>
    <site name="goal_4" pos="100 -100 0" rgba="0.9 0.6 0.1 0.6"/>

    <body name="robot_1" pos="141.421 0 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="robot_2" pos="100 100 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2" rgba="0.2 0.45 0.85 1"/>
    </body>
    <body name="robot_3" pos="0 141.421 0">
      <joint name="robot_3_x" axis="1 0 0"/>
      <joint name="robot_3_y" axis="0 1 0"/>
      <geom name="robot_3" rgba="0.2 0.65 0.3 1"/>
    </body>
    <body name="robot_4" pos="-100 100 0">
      <joint name="robot_4_x" axis="1 0 0"/>
      <joint name="robot_4_y" axis="0 1 0"/>
      <geom name="robot_4" rgba="0.9 0.6 0.1 1"/>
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
  </actuator>
</mujoco>
