<?xml version="1.0"?>
<!-- An iiwa14-like 7-DOF arm written for tbz_drake: iiwa14 link offsets and joint limits,
     primitive visual geometry only (no collision geometry, see docs/design.md section 9.1).
     In the zero configuration the arm points straight up; joint axes alternate z / y. -->
<robot name="iiwa_like">
  <link name="iiwa_link_0">
    <inertial><origin xyz="0 0 0.0788"/><mass value="5.0"/><inertia ixx="0.02046" iyy="0.02046" izz="0.02025" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0788"/><geometry><cylinder radius="0.09" length="0.1575"/></geometry><material name="c696"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <link name="iiwa_link_1">
    <inertial><origin xyz="0 0 0.1013"/><mass value="4.0"/><inertia ixx="0.01857" iyy="0.01857" izz="0.00980" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1013"/><geometry><cylinder radius="0.07" length="0.2025"/></geometry><material name="c964"><color rgba="0.85 0.85 0.85 1"/></material></visual>
  </link>
  <link name="iiwa_link_2">
    <inertial><origin xyz="0 0 0.1022"/><mass value="4.0"/><inertia ixx="0.01884" iyy="0.01884" izz="0.00980" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1022"/><geometry><cylinder radius="0.07" length="0.2045"/></geometry><material name="c696"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <link name="iiwa_link_3">
    <inertial><origin xyz="0 0 0.1077"/><mass value="3.0"/><inertia ixx="0.01478" iyy="0.01478" izz="0.00634" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1077"/><geometry><cylinder radius="0.065" length="0.2155"/></geometry><material name="c964"><color rgba="0.85 0.85 0.85 1"/></material></visual>
  </link>
  <link name="iiwa_link_4">
    <inertial><origin xyz="0 0 0.0922"/><mass value="2.7"/><inertia ixx="0.01009" iyy="0.01009" izz="0.00486" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0922"/><geometry><cylinder radius="0.06" length="0.1845"/></geometry><material name="c696"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <link name="iiwa_link_5">
    <inertial><origin xyz="0 0 0.1077"/><mass value="1.7"/><inertia ixx="0.00786" iyy="0.00786" izz="0.00257" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1077"/><geometry><cylinder radius="0.055" length="0.2155"/></geometry><material name="c964"><color rgba="0.85 0.85 0.85 1"/></material></visual>
  </link>
  <link name="iiwa_link_6">
    <inertial><origin xyz="0 0 0.0405"/><mass value="1.8"/><inertia ixx="0.00211" iyy="0.00211" izz="0.00225" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0405"/><geometry><cylinder radius="0.05" length="0.0810"/></geometry><material name="c696"><color rgba="0.9 0.5 0.1 1"/></material></visual>
  </link>
  <link name="iiwa_link_7">
    <inertial><origin xyz="0 0 0.0225"/><mass value="0.3"/><inertia ixx="0.00017" iyy="0.00017" izz="0.00024" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0225"/><geometry><cylinder radius="0.04" length="0.0450"/></geometry><material name="c964"><color rgba="0.85 0.85 0.85 1"/></material></visual>
  </link>
  <joint name="iiwa_joint_1" type="revolute">
    <parent link="iiwa_link_0"/><child link="iiwa_link_1"/>
    <origin xyz="0 0 0.1575"/><axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" velocity="1.48353" effort="320"/>
  </joint>
  <transmission name="iiwa_tran_1" type="SimpleTransmission"><actuator name="iiwa_motor_1"/><joint name="iiwa_joint_1"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="iiwa_joint_2" type="revolute">
    <parent link="iiwa_link_1"/><child link="iiwa_link_2"/>
    <origin xyz="0 0 0.2025"/><axis xyz="0 1 0"/>
    <limit lower="-2.09440" upper="2.09440" velocity="1.48353" effort="320"/>
  </joint>
  <transmission name="iiwa_tran_2" type="SimpleTransmission"><actuator name="iiwa_motor_2"/><joint name="iiwa_joint_2"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="iiwa_joint_3" type="revolute">
    <parent link="iiwa_link_2"/><child link="iiwa_link_3"/>
    <origin xyz="0 0 0.2045"/><axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" velocity="1.74533" effort="176"/>
  </joint>
  <transmission name="iiwa_tran_3" type="SimpleTransmission"><actuator name="iiwa_motor_3"/><joint name="iiwa_joint_3"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="iiwa_joint_4" type="revolute">
    <parent link="iiwa_link_3"/><child link="iiwa_link_4"/>
    <origin xyz="0 0 0.2155"/><axis xyz="0 -1 0"/>
    <limit lower="-2.09440" upper="2.09440" velocity="1.30900" effort="176"/>
  </joint>
  <transmission name="iiwa_tran_4" type="SimpleTransmission"><actuator name="iiwa_motor_4"/><joint name="iiwa_joint_4"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="iiwa_joint_5" type="revolute">
    <parent link="iiwa_link_4"/><child link="iiwa_link_5"/>
    <origin xyz="0 0 0.1845"/><axis xyz="0 0 1"/>
    <limit lower="-2.96706" upper="2.96706" velocity="2.26893" effort="110"/>
  </joint>
  <transmission name="iiwa_tran_5" type="SimpleTransmission"><actuator name="iiwa_motor_5"/><joint name="iiwa_joint_5"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="iiwa_joint_6" type="revolute">
    <parent link="iiwa_link_5"/><child link="iiwa_link_6"/>
    <origin xyz="0 0 0.2155"/><axis xyz="0 1 0"/>
    <limit lower="-2.09440" upper="2.09440" velocity="2.35619" effort="40"/>
  </joint>
  <transmission name="iiwa_tran_6" type="SimpleTransmission"><actuator name="iiwa_motor_6"/><joint name="iiwa_joint_6"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="iiwa_joint_7" type="revolute">
    <parent link="iiwa_link_6"/><child link="iiwa_link_7"/>
    <origin xyz="0 0 0.081"/><axis xyz="0 0 1"/>
    <limit lower="-3.05433" upper="3.05433" velocity="2.35619" effort="40"/>
  </joint>
  <transmission name="iiwa_tran_7" type="SimpleTransmission"><actuator name="iiwa_motor_7"/><joint name="iiwa_joint_7"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <!-- The flange: its frame E is the end effector of the controller (z out of the flange). -->
  <link name="iiwa_link_ee"/>
  <joint name="iiwa_joint_ee" type="fixed"><parent link="iiwa_link_7"/><child link="iiwa_link_ee"/>
    <origin xyz="0 0 0.045"/></joint>
  <!-- Nominal camera mount on the flange; a scenario sets the true and estimated X_EC. -->
  <link name="camera_mount">
    <visual><origin xyz="0 0 -0.02"/><geometry><box size="0.05 0.04 0.04"/></geometry>
      <material name="camera_black"><color rgba="0.1 0.1 0.1 1"/></material></visual>
  </link>
  <joint name="camera_mount_joint" type="fixed"><parent link="iiwa_link_ee"/><child link="camera_mount"/>
    <origin xyz="0.06 0 0.02"/></joint>
</robot>
