<!-- The paper's robot 1 alone: start (185, 160), goal (0, 0), wind (2, 2) m/s, |u| <= 1.
     The learner's single-robot benchmark (bench/single_robot.py). -->
<mujoco model="single_robot">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <text name="mtepp_wind" data="constant:2,2"/>
  </custom>

  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
  </default>

  <worldbody>
    <light pos="90 80 300" dir="0 0 -1" directional="true"/>
    <geom name="ground" type="plane" size="160 150 0.1" pos="92.5 80 -2" rgba="0.92 0.92 0.9 1"/>
    <site name="goal_1" type="cylinder" size="1.5 0.05" pos="0 0 0" rgba="0.85 0.2 0.2 0.6"/>
    <body name="robot_1" pos="185 160 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1" rgba="0.85 0.2 0.2 1"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="robot_1_ux" joint="robot_1_x"/>
    <motor name="robot_1_uy" joint="robot_1_y"/>
  </actuator>
</mujoco>
