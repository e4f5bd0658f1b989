<!-- Hostile: A weld of robot_1 to the world: it never moves, yet the run reports inputs. -->
<mujoco model="two">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>
  <custom>
    <numeric name="mtepp_safety_distance" data="30"/>
    <text name="mtepp_wind" data="constant:1,0"/>
  </custom>
  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="1" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
  </default>
  <worldbody>
    <site name="goal_1" pos="100 0 0"/>
    <site name="goal_2" pos="100 100 0"/>
    <body name="robot_1" pos="0 0 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1"/>
    </body>
    <body name="robot_2" pos="0 100 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="robot_1_ux" joint="robot_1_x"/>
    <motor name="robot_1_uy" joint="robot_1_y"/>
    <motor name="robot_2_ux" joint="robot_2_x"/>
    <motor name="robot_2_uy" joint="robot_2_y"/>
  </actuator>
  <equality>
    <weld name="pin" body1="robot_1"/>
  </equality>
</mujoco>
