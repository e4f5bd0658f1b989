<!-- The antipodal swap: 64 robots on a circle of radius 150 m centred at the origin, 5.625 degrees apart (adjacent starts 14.7 m apart), each going to the opposite point; every straight path crosses the centre. Constant wind (2, 2) m/s, r_s = 5 m. Written by harness.scenario.generate.circle_swap_scenario. Conventions: models/README.md. -->
<mujoco model="circle_64_swap">
  <option timestep="0.01" integrator="RK4" gravity="0 0 0"/>

  <custom>
    <numeric name="mtepp_safety_distance" data="5"/>
    <text name="mtepp_wind" data="constant:2,2"/>
  </custom>

  <default>
    <joint type="slide" limited="false"/>
    <geom type="sphere" size="2" mass="1" contype="0" conaffinity="0"/>
    <motor ctrlrange="-1 1" gear="1"/>
    <site type="cylinder" size="1.5 0.05" group="1"/>
  </default>

  <worldbody>
    <geom name="ground" type="plane" size="190 190 0.1" pos="0 0 -2"/>
    <site name="goal_1" pos="-150 0 0"/>
    <site name="goal_2" pos="-149.278 -14.703 0"/>
    <site name="goal_3" pos="-147.118 -29.264 0"/>
    <site name="goal_4" pos="-143.541 -43.543 0"/>
    <site name="goal_5" pos="-138.582 -57.403 0"/>
    <site name="goal_6" pos="-132.288 -70.71 0"/>
    <site name="goal_7" pos="-124.72 -83.336 0"/>
    <site name="goal_8" pos="-115.952 -95.159 0"/>
    <site name="goal_9" pos="-106.066 -106.066 0"/>
    <site name="goal_10" pos="-95.159 -115.952 0"/>
    <site name="goal_11" pos="-83.336 -124.72 0"/>
    <site name="goal_12" pos="-70.71 -132.288 0"/>
    <site name="goal_13" pos="-57.403 -138.582 0"/>
    <site name="goal_14" pos="-43.543 -143.541 0"/>
    <site name="goal_15" pos="-29.264 -147.118 0"/>
    <site name="goal_16" pos="-14.703 -149.278 0"/>
    <site name="goal_17" pos="0 -150 0"/>
    <site name="goal_18" pos="14.703 -149.278 0"/>
    <site name="goal_19" pos="29.264 -147.118 0"/>
    <site name="goal_20" pos="43.543 -143.541 0"/>
    <site name="goal_21" pos="57.403 -138.582 0"/>
    <site name="goal_22" pos="70.71 -132.288 0"/>
    <site name="goal_23" pos="83.336 -124.72 0"/>
    <site name="goal_24" pos="95.159 -115.952 0"/>
    <site name="goal_25" pos="106.066 -106.066 0"/>
    <site name="goal_26" pos="115.952 -95.159 0"/>
    <site name="goal_27" pos="124.72 -83.336 0"/>
    <site name="goal_28" pos="132.288 -70.71 0"/>
    <site name="goal_29" pos="138.582 -57.403 0"/>
    <site name="goal_30" pos="143.541 -43.543 0"/>
    <site name="goal_31" pos="147.118 -29.264 0"/>
    <site name="goal_32" pos="149.278 -14.703 0"/>
    <site name="goal_33" pos="150 0 0"/>
    <site name="goal_34" pos="149.278 14.703 0"/>
    <site name="goal_35" pos="147.118 29.264 0"/>
    <site name="goal_36" pos="143.541 43.543 0"/>
    <site name="goal_37" pos="138.582 57.403 0"/>
    <site name="goal_38" pos="132.288 70.71 0"/>
    <site name="goal_39" pos="124.72 83.336 0"/>
    <site name="goal_40" pos="115.952 95.159 0"/>
    <site name="goal_41" pos="106.066 106.066 0"/>
    <site name="goal_42" pos="95.159 115.952 0"/>
    <site name="goal_43" pos="83.336 124.72 0"/>
    <site name="goal_44" pos="70.71 132.288 0"/>
    <site name="goal_45" pos="57.403 138.582 0"/>
    <site name="goal_46" pos="43.543 143.541 0"/>
    <site name="goal_47" pos="29.264 147.118 0"/>
    <site name="goal_48" pos="14.703 149.278 0"/>
    <site name="goal_49" pos="0 150 0"/>
    <site name="goal_50" pos="-14.703 149.278 0"/>
    <site name="goal_51" pos="-29.264 147.118 0"/>
    <site name="goal_52" pos="-43.543 143.541 0"/>
    <site name="goal_53" pos="-57.403 138.582 0"/>
    <site name="goal_54" pos="-70.71 132.288 0"/>
    <site name="goal_55" pos="-83.336 124.72 0"/>
    <site name="goal_56" pos="-95.159 115.952 0"/>
    <site name="goal_57" pos="-106.066 106.066 0"/>
    <site name="goal_58" pos="-115.952 95.159 0"/>
    <site name="goal_59" pos="-124.72 83.336 0"/>
    <site name="goal_60" pos="-132.288 70.71 0"/>
    <site name="goal_61" pos="-138.582 57.403 0"/>
    <site name="goal_62" pos="-143.541 43.543 0"/>
    <site name="goal_63" pos="-147.118 29.264 0"/>
    <site name="goal_64" pos="-149.278 14.703 0"/>
    <body name="robot_1" pos="150 0 0">
      <joint name="robot_1_x" axis="1 0 0"/>
      <joint name="robot_1_y" axis="0 1 0"/>
      <geom name="robot_1"/>
    </body>
    <body name="robot_2" pos="149.278 14.703 0">
      <joint name="robot_2_x" axis="1 0 0"/>
      <joint name="robot_2_y" axis="0 1 0"/>
      <geom name="robot_2"/>
    </body>
    <body name="robot_3" pos="147.118 29.264 0">
      <joint name="robot_3_x" axis="1 0 0"/>
      <joint name="robot_3_y" axis="0 1 0"/>
      <geom name="robot_3"/>
    </body>
    <body name="robot_4" pos="143.541 43.543 0">
      <joint name="robot_4_x" axis="1 0 0"/>
      <joint name="robot_4_y" axis="0 1 0"/>
      <geom name="robot_4"/>
    </body>
    <body name="robot_5" pos="138.582 57.403 0">
      <joint name="robot_5_x" axis="1 0 0"/>
      <joint name="robot_5_y" axis="0 1 0"/>
      <geom name="robot_5"/>
    </body>
    <body name="robot_6" pos="132.288 70.71 0">
      <joint name="robot_6_x" axis="1 0 0"/>
      <joint name="robot_6_y" axis="0 1 0"/>
      <geom name="robot_6"/>
    </body>
    <body name="robot_7" pos="124.72 83.336 0">
      <joint name="robot_7_x" axis="1 0 0"/>
      <joint name="robot_7_y" axis="0 1 0"/>
      <geom name="robot_7"/>
    </body>
    <body name="robot_8" pos="115.952 95.159 0">
      <joint name="robot_8_x" axis="1 0 0"/>
      <joint name="robot_8_y" axis="0 1 0"/>
      <geom name="robot_8"/>
    </body>
    <body name="robot_9" pos="106.066 106.066 0">
      <joint name="robot_9_x" axis="1 0 0"/>
      <joint name="robot_9_y" axis="0 1 0"/>
      <geom name="robot_9"/>
    </body>
    <body name="robot_10" pos="95.159 115.952 0">
      <joint name="robot_10_x" axis="1 0 0"/>
      <joint name="robot_10_y" axis="0 1 0"/>
      <geom name="robot_10"/>
    </body>
    <body name="robot_11" pos="83.336 124.72 0">
      <joint name="robot_11_x" axis="1 0 0"/>
      <joint name="robot_11_y" axis="0 1 0"/>
      <geom name="robot_11"/>
    </body>
    <body name="robot_12" pos="70.71 132.288 0">
      <joint name="robot_12_x" axis="1 0 0"/>
      <joint name="robot_12_y" axis="0 1 0"/>
      <geom name="robot_12"/>
    </body>
    <body name="robot_13" pos="57.403 138.582 0">
      <joint name="robot_13_x" axis="1 0 0"/>
      <joint name="robot_13_y" axis="0 1 0"/>
      <geom name="robot_13"/>
    </body>
    <body name="robot_14" pos="43.543 143.541 0">
      <joint name="robot_14_x" axis="1 0 0"/>
      <joint name="robot_14_y" axis="0 1 0"/>
      <geom name="robot_14"/>
    </body>
    <body name="robot_15" pos="29.264 147.118 0">
      <joint name="robot_15_x" axis="1 0 0"/>
      <joint name="robot_15_y" axis="0 1 0"/>
      <geom name="robot_15"/>
    </body>
    <body name="robot_16" pos="14.703 149.278 0">
      <joint name="robot_16_x" axis="1 0 0"/>
      <joint name="robot_16_y" axis="0 1 0"/>
      <geom name="robot_16"/>
    </body>
    <body name="robot_17" pos="0 150 0">
      <joint name="robot_17_x" axis="1 0 0"/>
      <joint name="robot_17_y" axis="0 1 0"/>
      <geom name="robot_17"/>
    </body>
    <body name="robot_18" pos="-14.703 149.278 0">
      <joint name="robot_18_x" axis="1 0 0"/>
      <joint name="robot_18_y" axis="0 1 0"/>
      <geom name="robot_18"/>
    </body>
    <body name="robot_19" pos="-29.264 147.118 0">
      <joint name="robot_19_x" axis="1 0 0"/>
      <joint name="robot_19_y" axis="0 1 0"/>
      <geom name="robot_19"/>
    </body>
    <body name="robot_20" pos="-43.543 143.541 0">
      <joint name="robot_20_x" axis="1 0 0"/>
      <joint name="robot_20_y" axis="0 1 0"/>
      <geom name="robot_20"/>
    </body>
    <body name="robot_21" pos="-57.403 138.582 0">
      <joint name="robot_21_x" axis="1 0 0"/>
      <joint name="robot_21_y" axis="0 1 0"/>
      <geom name="robot_21"/>
    </body>
    <body name="robot_22" pos="-70.71 132.288 0">
      <joint name="robot_22_x" axis="1 0 0"/>
      <joint name="robot_22_y" axis="0 1 0"/>
      <geom name="robot_22"/>
    </body>
    <body name="robot_23" pos="-83.336 124.72 0">
      <joint name="robot_23_x" axis="1 0 0"/>
      <joint name="robot_23_y" axis="0 1 0"/>
      <geom name="robot_23"/>
    </body>
    <body name="robot_24" pos="-95.159 115.952 0">
      <joint name="robot_24_x" axis="1 0 0"/>
      <joint name="robot_24_y" axis="0 1 0"/>
      <geom name="robot_24"/>
    </body>
    <body name="robot_25" pos="-106.066 106.066 0">
      <joint name="robot_25_x" axis="1 0 0"/>
      <joint name="robot_25_y" axis="0 1 0"/>
      <geom name="robot_25"/>
    </body>
    <body name="robot_26" pos="-115.952 95.159 0">
      <joint name="robot_26_x" axis="1 0 0"/>
      <joint name="robot_26_y" axis="0 1 0"/>
      <geom name="robot_26"/>
    </body>
    <body name="robot_27" pos="-124.72 83.336 0">
      <joint name="robot_27_x" axis="1 0 0"/>
      <joint name="robot_27_y" axis="0 1 0"/>
      <geom name="robot_27"/>
    </body>
    <body name="robot_28" pos="-132.288 70.71 0">
      <joint name="robot_28_x" axis="1 0 0"/>
      <joint name="robot_28_y" axis="0 1 0"/>
      <geom name="robot_28"/>
    </body>
    <body name="robot_29" pos="-138.582 57.403 0">
      <joint name="robot_29_x" axis="1 0 0"/>
      <joint name="robot_29_y" axis="0 1 0"/>
      <geom name="robot_29"/>
    </body>
    <body name="robot_30" pos="-143.541 43.543 0">
      <joint name="robot_30_x" axis="1 0 0"/>
      <joint name="robot_30_y" axis="0 1 0"/>
      <geom name="robot_30"/>
    </body>
    <body name="robot_31" pos="-147.118 29.264 0">
      <joint name="robot_31_x" axis="1 0 0"/>
      <joint name="robot_31_y" axis="0 1 0"/>
      <geom name="robot_31"/>
    </body>
    <body name="robot_32" pos="-149.278 14.703 0">
      <joint name="robot_32_x" axis="1 0 0"/>
      <joint name="robot_32_y" axis="0 1 0"/>
      <geom name="robot_32"/>
    </body>
    <body name="robot_33" pos="-150 0 0">
      <joint name="robot_33_x" axis="1 0 0"/>
      <joint name="robot_33_y" axis="0 1 0"/>
      <geom name="robot_33"/>
    </body>
    <body name="robot_34" pos="-149.278 -14.703 0">
      <joint name="robot_34_x" axis="1 0 0"/>
      <joint name="robot_34_y" axis="0 1 0"/>
      <geom name="robot_34"/>
    </body>
    <body name="robot_35" pos="-147.118 -29.264 0">
      <joint name="robot_35_x" axis="1 0 0"/>
      <joint name="robot_35_y" axis="0 1 0"/>
      <geom name="robot_35"/>
    </body>
    <body name="robot_36" pos="-143.541 -43.543 0">
      <joint name="robot_36_x" axis="1 0 0"/>
      <joint name="robot_36_y" axis="0 1 0"/>
      <geom name="robot_36"/>
    </body>
    <body name="robot_37" pos="-138.582 -57.403 0">
      <joint name="robot_37_x" axis="1 0 0"/>
      <joint name="robot_37_y" axis="0 1 0"/>
      <geom name="robot_37"/>
    </body>
    <body name="robot_38" pos="-132.288 -70.71 0">
      <joint name="robot_38_x" axis="1 0 0"/>
      <joint name="robot_38_y" axis="0 1 0"/>
      <geom name="robot_38"/>
    </body>
    <body name="robot_39" pos="-124.72 -83.336 0">
      <joint name="robot_39_x" axis="1 0 0"/>
      <joint name="robot_39_y" axis="0 1 0"/>
      <geom name="robot_39"/>
    </body>
    <body name="robot_40" pos="-115.952 -95.159 0">
      <joint name="robot_40_x" axis="1 0 0"/>
      <joint name="robot_40_y" axis="0 1 0"/>
      <geom name="robot_40"/>
    </body>
    <body name="robot_41" pos="-106.066 -106.066 0">
      <joint name="robot_41_x" axis="1 0 0"/>
      <joint name="robot_41_y" axis="0 1 0"/>
      <geom name="robot_41"/>
    </body>
    <body name="robot_42" pos="-95.159 -115.952 0">
      <joint name="robot_42_x" axis="1 0 0"/>
      <joint name="robot_42_y" axis="0 1 0"/>
      <geom name="robot_42"/>
    </body>
    <body name="robot_43" pos="-83.336 -124.72 0">
      <joint name="robot_43_x" axis="1 0 0"/>
      <joint name="robot_43_y" axis="0 1 0"/>
      <geom name="robot_43"/>
    </body>
    <body name="robot_44" pos="-70.71 -132.288 0">
      <joint name="robot_44_x" axis="1 0 0"/>
      <joint name="robot_44_y" axis="0 1 0"/>
      <geom name="robot_44"/>
    </body>
    <body name="robot_45" pos="-57.403 -138.582 0">
      <joint name="robot_45_x" axis="1 0 0"/>
      <joint name="robot_45_y" axis="0 1 0"/>
      <geom name="robot_45"/>
    </body>
    <body name="robot_46" pos="-43.543 -143.541 0">
      <joint name="robot_46_x" axis="1 0 0"/>
      <joint name="robot_46_y" axis="0 1 0"/>
      <geom name="robot_46"/>
    </body>
    <body name="robot_47" pos="-29.264 -147.118 0">
      <joint name="robot_47_x" axis="1 0 0"/>
      <joint name="robot_47_y" axis="0 1 0"/>
      <geom name="robot_47"/>
    </body>
    <body name="robot_48" pos="-14.703 -149.278 0">
      <joint name="robot_48_x" axis="1 0 0"/>
      <joint name="robot_48_y" axis="0 1 0"/>
      <geom name="robot_48"/>
    </body>
    <body name="robot_49" pos="0 -150 0">
      <joint name="robot_49_x" axis="1 0 0"/>
      <joint name="robot_49_y" axis="0 1 0"/>
      <geom name="robot_49"/>
    </body>
    <body name="robot_50" pos="14.703 -149.278 0">
      <joint name="robot_50_x" axis="1 0 0"/>
      <joint name="robot_50_y" axis="0 1 0"/>
      <geom name="robot_50"/>
    </body>
    <body name="robot_51" pos="29.264 -147.118 0">
      <joint name="robot_51_x" axis="1 0 0"/>
      <joint name="robot_51_y" axis="0 1 0"/>
      <geom name="robot_51"/>
    </body>
    <body name="robot_52" pos="43.543 -143.541 0">
      <joint name="robot_52_x" axis="1 0 0"/>
      <joint name="robot_52_y" axis="0 1 0"/>
      <geom name="robot_52"/>
    </body>
    <body name="robot_53" pos="57.403 -138.582 0">
      <joint name="robot_53_x" axis="1 0 0"/>
      <joint name="robot_53_y" axis="0 1 0"/>
      <geom name="robot_53"/>
    </body>
    <body name="robot_54" pos="70.71 -132.288 0">
      <joint name="robot_54_x" axis="1 0 0"/>
      <joint name="robot_54_y" axis="0 1 0"/>
      <geom name="robot_54"/>
    </body>
    <body name="robot_55" pos="83.336 -124.72 0">
      <joint name="robot_55_x" axis="1 0 0"/>
      <joint name="robot_55_y" axis="0 1 0"/>
      <geom name="robot_55"/>
    </body>
    <body name="robot_56" pos="95.159 -115.952 0">
      <joint name="robot_56_x" axis="1 0 0"/>
      <joint name="robot_56_y" axis="0 1 0"/>
      <geom name="robot_56"/>
    </body>
    <body name="robot_57" pos="106.066 -106.066 0">
      <joint name="robot_57_x" axis="1 0 0"/>
      <joint name="robot_57_y" axis="0 1 0"/>
      <geom name="robot_57"/>
    </body>
    <body name="robot_58" pos="115.952 -95.159 0">
      <joint name="robot_58_x" axis="1 0 0"/>
      <joint name="robot_58_y" axis="0 1 0"/>
      <geom name="robot_58"/>
    </body>
    <body name="robot_59" pos="124.72 -83.336 0">
      <joint name="robot_59_x" axis="1 0 0"/>
      <joint name="robot_59_y" axis="0 1 0"/>
      <geom name="robot_59"/>
    </body>
    <body name="robot_60" pos="132.288 -70.71 0">
      <joint name="robot_60_x" axis="1 0 0"/>
      <joint name="robot_60_y" axis="0 1 0"/>
      <geom name="robot_60"/>
    </body>
    <body name="robot_61" pos="138.582 -57.403 0">
      <joint name="robot_61_x" axis="1 0 0"/>
      <joint name="robot_61_y" axis="0 1 0"/>
      <geom name="robot_61"/>
    </body>
    <body name="robot_62" pos="143.541 -43.543 0">
      <joint name="robot_62_x" axis="1 0 0"/>
      <joint name="robot_62_y" axis="0 1 0"/>
      <geom name="robot_62"/>
    </body>
    <body name="robot_63" pos="147.118 -29.264 0">
      <joint name="robot_63_x" axis="1 0 0"/>
      <joint name="robot_63_y" axis="0 1 0"/>
      <geom name="robot_63"/>
    </body>
    <body name="robot_64" pos="149.278 -14.703 0">
      <joint name="robot_64_x" axis="1 0 0"/>
      <joint name="robot_64_y" axis="0 1 0"/>
      <geom name="robot_64"/>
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
    <motor name="robot_9_ux" joint="robot_9_x"/>
    <motor name="robot_9_uy" joint="robot_9_y"/>
    <motor name="robot_10_ux" joint="robot_10_x"/>
    <motor name="robot_10_uy" joint="robot_10_y"/>
    <motor name="robot_11_ux" joint="robot_11_x"/>
    <motor name="robot_11_uy" joint="robot_11_y"/>
    <motor name="robot_12_ux" joint="robot_12_x"/>
    <motor name="robot_12_uy" joint="robot_12_y"/>
    <motor name="robot_13_ux" joint="robot_13_x"/>
    <motor name="robot_13_uy" joint="robot_13_y"/>
    <motor name="robot_14_ux" joint="robot_14_x"/>
    <motor name="robot_14_uy" joint="robot_14_y"/>
    <motor name="robot_15_ux" joint="robot_15_x"/>
    <motor name="robot_15_uy" joint="robot_15_y"/>
    <motor name="robot_16_ux" joint="robot_16_x"/>
    <motor name="robot_16_uy" joint="robot_16_y"/>
    <motor name="robot_17_ux" joint="robot_17_x"/>
    <motor name="robot_17_uy" joint="robot_17_y"/>
    <motor name="robot_18_ux" joint="robot_18_x"/>
    <motor name="robot_18_uy" joint="robot_18_y"/>
    <motor name="robot_19_ux" joint="robot_19_x"/>
    <motor name="robot_19_uy" joint="robot_19_y"/>
    <motor name="robot_20_ux" joint="robot_20_x"/>
    <motor name="robot_20_uy" joint="robot_20_y"/>
    <motor name="robot_21_ux" joint="robot_21_x"/>
    <motor name="robot_21_uy" joint="robot_21_y"/>
    <motor name="robot_22_ux" joint="robot_22_x"/>
    <motor name="robot_22_uy" joint="robot_22_y"/>
    <motor name="robot_23_ux" joint="robot_23_x"/>
    <motor name="robot_23_uy" joint="robot_23_y"/>
    <motor name="robot_24_ux" joint="robot_24_x"/>
    <motor name="robot_24_uy" joint="robot_24_y"/>
    <motor name="robot_25_ux" joint="robot_25_x"/>
    <motor name="robot_25_uy" joint="robot_25_y"/>
    <motor name="robot_26_ux" joint="robot_26_x"/>
    <motor name="robot_26_uy" joint="robot_26_y"/>
    <motor name="robot_27_ux" joint="robot_27_x"/>
    <motor name="robot_27_uy" joint="robot_27_y"/>
    <motor name="robot_28_ux" joint="robot_28_x"/>
    <motor name="robot_28_uy" joint="robot_28_y"/>
    <motor name="robot_29_ux" joint="robot_29_x"/>
    <motor name="robot_29_uy" joint="robot_29_y"/>
    <motor name="robot_30_ux" joint="robot_30_x"/>
    <motor name="robot_30_uy" joint="robot_30_y"/>
    <motor name="robot_31_ux" joint="robot_31_x"/>
    <motor name="robot_31_uy" joint="robot_31_y"/>
    <motor name="robot_32_ux" joint="robot_32_x"/>
    <motor name="robot_32_uy" joint="robot_32_y"/>
    <motor name="robot_33_ux" joint="robot_33_x"/>
    <motor name="robot_33_uy" joint="robot_33_y"/>
    <motor name="robot_34_ux" joint="robot_34_x"/>
    <motor name="robot_34_uy" joint="robot_34_y"/>
    <motor name="robot_35_ux" joint="robot_35_x"/>
    <motor name="robot_35_uy" joint="robot_35_y"/>
    <motor name="robot_36_ux" joint="robot_36_x"/>
    <motor name="robot_36_uy" joint="robot_36_y"/>
    <motor name="robot_37_ux" joint="robot_37_x"/>
    <motor name="robot_37_uy" joint="robot_37_y"/>
    <motor name="robot_38_ux" joint="robot_38_x"/>
    <motor name="robot_38_uy" joint="robot_38_y"/>
    <motor name="robot_39_ux" joint="robot_39_x"/>
    <motor name="robot_39_uy" joint="robot_39_y"/>
    <motor name="robot_40_ux" joint="robot_40_x"/>
    <motor name="robot_40_uy" joint="robot_40_y"/>
    <motor name="robot_41_ux" joint="robot_41_x"/>
    <motor name="robot_41_uy" joint="robot_41_y"/>
    <motor name="robot_42_ux" joint="robot_42_x"/>
    <motor name="robot_42_uy" joint="robot_42_y"/>
    <motor name="robot_43_ux" joint="robot_43_x"/>
    <motor name="robot_43_uy" joint="robot_43_y"/>
    <motor name="robot_44_ux" joint="robot_44_x"/>
    <motor name="robot_44_uy" joint="robot_44_y"/>
    <motor name="robot_45_ux" joint="robot_45_x"/>
    <motor name="robot_45_uy" joint="robot_45_y"/>
    <motor name="robot_46_ux" joint="robot_46_x"/>
    <motor name="robot_46_uy" joint="robot_46_y"/>
    <motor name="robot_47_ux" joint="robot_47_x"/>
    <motor name="robot_47_uy" joint="robot_47_y"/>
    <motor name="robot_48_ux" joint="robot_48_x"/>
    <motor name="robot_48_uy" joint="robot_48_y"/>
    <motor name="robot_49_ux" joint="robot_49_x"/>
    <motor name="robot_49_uy" joint="robot_49_y"/>
    <motor name="robot_50_ux" joint="robot_50_x"/>
    <motor name="robot_50_uy" joint="robot_50_y"/>
    <motor name="robot_51_ux" joint="robot_51_x"/>
    <motor name="robot_51_uy" joint="robot_51_y"/>
    <motor name="robot_52_ux" joint="robot_52_x"/>
    <motor name="robot_52_uy" joint="robot_52_y"/>
    <motor name="robot_53_ux" joint="robot_53_x"/>
    <motor name="robot_53_uy" joint="robot_53_y"/>
    <motor name="robot_54_ux" joint="robot_54_x"/>
    <motor name="robot_54_uy" joint="robot_54_y"/>
    <motor name="robot_55_ux" joint="robot_55_x"/>
    <motor name="robot_55_uy" joint="robot_55_y"/>
    <motor name="robot_56_ux" joint="robot_56_x"/>
    <motor name="robot_56_uy" joint="robot_56_y"/>
    <motor name="robot_57_ux" joint="robot_57_x"/>
    <motor name="robot_57_uy" joint="robot_57_y"/>
    <motor name="robot_58_ux" joint="robot_58_x"/>
    <motor name="robot_58_uy" joint="robot_58_y"/>
    <motor name="robot_59_ux" joint="robot_59_x"/>
    <motor name="robot_59_uy" joint="robot_59_y"/>
    <motor name="robot_60_ux" joint="robot_60_x"/>
    <motor name="robot_60_uy" joint="robot_60_y"/>
    <motor name="robot_61_ux" joint="robot_61_x"/>
    <motor name="robot_61_uy" joint="robot_61_y"/>
    <motor name="robot_62_ux" joint="robot_62_x"/>
    <motor name="robot_62_uy" joint="robot_62_y"/>
    <motor name="robot_63_ux" joint="robot_63_x"/>
    <motor name="robot_63_uy" joint="robot_63_y"/>
    <motor name="robot_64_ux" joint="robot_64_x"/>
    <motor name="robot_64_uy" joint="robot_64_y"/>
  </actuator>
</mujoco>
