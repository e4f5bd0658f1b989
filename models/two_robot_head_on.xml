<!-- Two robots exactly head-on on one line: robot 1 from (-150, 0) to (150, 0), robot 2 from
     (150, 0) to (-150, 0). Nothing in the geometry says which side to pass on; the crosswind
     (0, 1.5) m/s pushes both the same way. |u| <= 1 m/s^2, r_s = 30 m.
     Tests: issue 4's head-on test (they must pass with min separation >= r_s, wind unknown).
     Conventions: models/README.md. -->
<mujoco model="two_robot_head_on">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <numeric name="mtepp_rho" data="1"/>
    <numeric name="mtepp_beta" data="1"/>
    <numeric name="mtepp_safety_distance" data="30"/>
    <numeric name="mtepp_repulsor_kappa" data="0.95 0.2"/>
    <numeric name="mtepp_repulsor_delta" data="1"/>
    <numeric name="mtepp_energy_weight" data="1"/>
    <text name="mtepp_wind" data="constant:0,1.5"/>
  </custom>

  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
    <site type="cylinder" size="1.5 0.05" group="1"/>
  </default>

  <worldbody>
    <light pos="0 0 300" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="190 80 0.1" pos="0 0 -2" rgba="0.92 0.92 0.9 1"/>

    <site name="goal_1" pos="150 0 0" rgba="0.85 0.2 0.2 0.6"/>
    <site name="goal_2" pos="-150 0 0" rgba="0.2 0.45 0.85 0.6"/>

    <body name="robot_1" pos="-150 0 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1" rgba="0.85 0.2 0.2 1"/>
    </body>
    <body name="robot_2" pos="150 0 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2" rgba="0.2 0.45 0.85 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="robot_1_ux" joint="robot_1_x"/>
    <motor name="robot_1_uy" joint="robot_1_y"/>
    <motor name="robot_2_ux" joint="robot_2_x"/>
    <motor name="robot_2_uy" joint="robot_2_y"/>
  </actuator>
</mujoco>
