<?xml version="1.0"?>
<robot name="snake8">
  <link name="world"/>
  <joint name="mount_fixed" type="fixed">
    <parent link="world"/>
   in xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j1_y_link"/>
  <joint name="j1_to_link1" type="fixed">
    <parent link="j1_y_link"/>
    <child link="link1"/>
    <origin xyz="-0 -0 0.043" rpy="0 0 0"/>
  </joint>
  <link name="link1">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="link.stl" scale="1 1 1"/></geometry>
    </visual>
  </link>
  <joint name="j2_x" type="revolute">
    <parent link="link1"/>
    <child link="j2_x_link"/>
    <origin xyz="0 0 0.043" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j2_x_link"/>
  <joint name="j2_y" type="revolute">
    <parent link="j2_x_link"/>
    <child link="j2_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j2_y_link"/>
  <joint name="j2_to_link2" type="fixed">
    <parent link="j2_y_link"/>
    <child link="link1"/>
    <origin xyz="-0 -0 0.046" rpy="0 0 0"/>
  </joint>
  <link name="link2">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="link.stl" scale="1 1 1"/></geometry>
    </visual>
  </link>
  <joint name="j3_x" type="revolute">
    <parent link="link2"/>
    <child link="j3_x_link"/>
    <origin xyz="0 0 0.046" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j3_x_link"/>
  <joint name="j3_y" type="revolute">
    <parent link="j3_x_link"/>
    <child link="j3_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j3_y_link"/>
  <joint name="j3_to_link3" type="fixed">
    <parent link="j3_y_link"/>
    <child link="link3"/>
    <origin xyz="-0 -0 0.042" rpy="0 0 0"/>
  </joint>
  <link name="link3">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="link.stl" scale="1 1 1"/></geometry>
    </visual>
  </link>
  <joint name="j4_x" type="revolute">
    <parent link="link3"/>
    <child link="j4_x_link"/>
    <origin xyz="0 0 0.042" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="27" velocity="3"/>
  </joint>
  <link name="j4_x_link"/>
  <joint name="j4_y" type="revolute">
    <parent link="j4_x_link"/>
    <child link="j4_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j4_y_link"/>
  <joint name="j4_to_link4" type="fixed">
    <parent link="j4_y_link"/>
    <child link="link4"/>
    <origin xyz="-0 -0 0.044" rpy="0 0 0"/>
  </joint>
  <link name="link4">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="link.stl" scale="1 1 1"/></geometry>
    </visual>
  </link>
  <joint name="j5_x" type="revolute">
    <parent link="link4"/>
    <child link="j5_x_link"/>
    <origin xyz="0 0 0.044" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j5_x_link"/>
  <joint name="j5_y" type="revolute">
    <parent link="j5_x_link"/>
    <child link="j5_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j5_y_link"/>
  <joint name="j5_to_link5" type="fixed">
    <parent link="j5_y_link"/>
    <child link="link5"/>
    <origin xyz="-0 -0 0.041" rpy="0 0 0"/>
  </joint>
  <link name="link5">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="link.stl" scale="1 1 1"/></geometry>
    </visual>
  </link>
  <joint name="j6_x" type="revolute">
    <parent link="link5"/>
    <child link="j6_x_link"/>
    <origin xyz="0 0 0.041" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j6_x_link"/>
  <joint name="j6_y" type="revolute">
    <parent link="j6_x_link"/>
    <child link="j6_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j6_y_link"/>
  <joint name="j6_to_link6" type="fixed">
    <parent link="j6_y_link"/>
    <child link="link6"/>
    <origin xyz="-0 -0 0.0435" rpy="0 0 0"/>
  </joint>
  <link name="link6">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="link.stl" scale="1 1 1"/></geometry>
    </visual>
  </link>
  <joint name="j7_x" type="revolute">
    <parent link="link6"/>
    <child link="j7_x_link"/>
    <origin xyz="0 0 0.0435" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j7_x_link"/>
  <joint name="j7_y" type="revolute">
    <parent link="j7_x_link"/>
    <child link="j7_y_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.340621025259" upper="0.340621025259" effort="10" velocity="3"/>
  </joint>
  <link name="j7_y_link"/>
  <joint name="j7_to_link7" type="fixed">
    <parent link="j7_y_link"/>
    <child link="link7"/>
    <origin xyz="-0 -0 0.04" rpy="0 0 0"/>
  </joint>
  <link name="link7">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="link.stl" scale="1 1 1"/></geometry>
    </visual>
  </link>
</robot>
