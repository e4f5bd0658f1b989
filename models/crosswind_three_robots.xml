<!-- The paper's section V robots (starts (185, 160), (0, 160), (90, 150); goals (0, 0), (185, 0),
     (0, 60)) under a different wind: (-2.5, 1.2) m/s, speed 2.77 m/s, blowing from the
     east-south-east: against every robot in y (all travel south) and against robot 2 in x, where
     the paper's (2, 2) helped it. |u| <= 1 m/s^2, r_s = 30 m.
     Tests: the learner does not depend on the paper's wind (issue 4's "a different wind direction
     and speed up to 3 m/s"). Conventions: models/README.md. -->
<mujoco model="crosswind_three_robots">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <numeric name="mtepp_rho" data="1"/>
    <numeric name="mtepp_beta" data="1"/>
    <numeric name="mtepp_safety_distance" data="30"/>
    <numeric name="mtepp_repulsor_kappa" data="0.95 0.2"/>
    <numeric name="mtepp_repulsor_delta" data="1"/>
    <numeric name="mtepp_energy_weight" data="1"/>
    <text name="mtepp_wind" data="constant:-2.5,1.2"/>
  </custom>

  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
    <site type="cylinder" size="1.5 0.05" group="1"/>
  </default>

  <worldbody>
    <light pos="90 80 300" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="160 150 0.1" pos="92.5 80 -2" rgba="0.92 0.92 0.9 1"/>

    <site name="goal_1" pos="0 0 0" rgba="0.85 0.2 0.2 0.6"/>
    <site name="goal_2" pos="185 0 0" rgba="0.2 0.45 0.85 0.6"/>
    <site name="goal_3" pos="0 60 0" rgba="0.2 0.65 0.3 0.6"/>

    <body name="robot_1" pos="185 160 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="robot_2" pos="0 160 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2" rgba="0.2 0.45 0.85 1"/>
    </body>
    <body name="robot_3" pos="90 150 0">
      <joint name="robot_3_x" axis="1 0 0"/>
      <joint name="robot_3_y" axis="0 1 0"/>
      <geom name="robot_3" rgba="0.2 0.65 0.3 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="robot_1_ux" joint="robot_1_x"/>
    <motor name="robot_1_uy" joint="robot_1_y"/>
    <motor name="robot_2_ux" joint="robot_2_x"/>
    <motor name="robot_2_uy" joint="robot_2_y"/>
    <motor name="robot_3_ux" joint="robot_3_x"/>
    <motor name="robot_3_uy" joint="robot_3_y"/>
  </actuator>
</mujoco>
