<?xml version="1.0"?>
<!-- A 6-joint arm written for tbz_drake (not iiwa-like): shoulder 0.16 m, upper arm 0.43 m,
     forearm 0.39 m, wrist links 0.13 / 0.10 / 0.10 m, the wrist turning +-360 deg; primitive
     visual geometry only. In the zero configuration it points straight up; the axes are
     z, y, y, y, x, z, so the last one turns the flange about its own z. -->
<robot name="six_joint_arm">
  <link name="arm6_base">
    <inertial><origin xyz="0 0 0.0800"/><mass value="4.0"/><inertia ixx="0.01416" iyy="0.01416" izz="0.01125" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0800"/><geometry><cylinder radius="0.075" length="0.1600"/></geometry><material name="c0"><color rgba="0.3 0.35 0.45 1"/></material></visual>
  </link>
  <link name="arm6_shoulder">
    <inertial><origin xyz="0 0 0.0300"/><mass value="3.7"/><inertia ixx="0.00564" iyy="0.00564" izz="0.00907" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0300"/><geometry><cylinder radius="0.07" length="0.0600"/></geometry><material name="c1"><color rgba="0.75 0.78 0.8 1"/></material></visual>
  </link>
  <link name="arm6_upper_arm">
    <inertial><origin xyz="0 0 0.2150"/><mass value="8.4"/><inertia ixx="0.13699" iyy="0.13699" izz="0.01512" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.2150"/><geometry><cylinder radius="0.06" length="0.4300"/></geometry><material name="c0"><color rgba="0.3 0.35 0.45 1"/></material></visual>
  </link>
  <link name="arm6_forearm">
    <inertial><origin xyz="0 0 0.1950"/><mass value="2.3"/><inertia ixx="0.03059" iyy="0.03059" izz="0.00288" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.1950"/><geometry><cylinder radius="0.05" length="0.3900"/></geometry><material name="c1"><color rgba="0.75 0.78 0.8 1"/></material></visual>
  </link>
  <link name="arm6_wrist_1">
    <inertial><origin xyz="0 0 0.0650"/><mass value="1.2"/><inertia ixx="0.00230" iyy="0.00230" izz="0.00121" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0650"/><geometry><cylinder radius="0.045" length="0.1300"/></geometry><material name="c0"><color rgba="0.3 0.35 0.45 1"/></material></visual>
  </link>
  <link name="arm6_wrist_2">
    <inertial><origin xyz="0 0 0.0500"/><mass value="1.2"/><inertia ixx="0.00161" iyy="0.00161" izz="0.00121" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0500"/><geometry><cylinder radius="0.045" length="0.1000"/></geometry><material name="c1"><color rgba="0.75 0.78 0.8 1"/></material></visual>
  </link>
  <link name="arm6_wrist_3">
    <inertial><origin xyz="0 0 0.0500"/><mass value="0.25"/><inertia ixx="0.00031" iyy="0.00031" izz="0.00020" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.0500"/><geometry><cylinder radius="0.04" length="0.1000"/></geometry><material name="c0"><color rgba="0.3 0.35 0.45 1"/></material></visual>
  </link>
  <link name="arm6_flange"/>
  <joint name="arm6_joint_1" type="revolute">
    <parent link="arm6_base"/><child link="arm6_shoulder"/>
    <origin xyz="0 0 0.16"/><axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" velocity="2.0944" effort="150"/>
  </joint>
  <transmission name="arm6_tran_1" type="SimpleTransmission"><actuator name="arm6_motor_1"/><joint name="arm6_joint_1"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="arm6_joint_2" type="revolute">
    <parent link="arm6_shoulder"/><child link="arm6_upper_arm"/>
    <origin xyz="0 0 0.0"/><axis xyz="0 1 0"/>
    <limit lower="-3.14159" upper="3.14159" velocity="2.0944" effort="150"/>
  </joint>
  <transmission name="arm6_tran_2" type="SimpleTransmission"><actuator name="arm6_motor_2"/><joint name="arm6_joint_2"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="arm6_joint_3" type="revolute">
    <parent link="arm6_upper_arm"/><child link="arm6_forearm"/>
    <origin xyz="0 0 0.43"/><axis xyz="0 1 0"/>
    <limit lower="-2.79253" upper="2.79253" velocity="3.14159" effort="150"/>
  </joint>
  <transmission name="arm6_tran_3" type="SimpleTransmission"><actuator name="arm6_motor_3"/><joint name="arm6_joint_3"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="arm6_joint_4" type="revolute">
    <parent link="arm6_forearm"/><child link="arm6_wrist_1"/>
    <origin xyz="0 0 0.39"/><axis xyz="0 1 0"/>
    <limit lower="-6.28319" upper="6.28319" velocity="3.14159" effort="28"/>
  </joint>
  <transmission name="arm6_tran_4" type="SimpleTransmission"><actuator name="arm6_motor_4"/><joint name="arm6_joint_4"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="arm6_joint_5" type="revolute">
    <parent link="arm6_wrist_1"/><child link="arm6_wrist_2"/>
    <origin xyz="0 0 0.13"/><axis xyz="1 0 0"/>
    <limit lower="-6.28319" upper="6.28319" velocity="3.14159" effort="28"/>
  </joint>
  <transmission name="arm6_tran_5" type="SimpleTransmission"><actuator name="arm6_motor_5"/><joint name="arm6_joint_5"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="arm6_joint_6" type="revolute">
    <parent link="arm6_wrist_2"/><child link="arm6_wrist_3"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-6.28319" upper="6.28319" velocity="3.14159" effort="28"/>
  </joint>
  <transmission name="arm6_tran_6" type="SimpleTransmission"><actuator name="arm6_motor_6"/><joint name="arm6_joint_6"/><mechanicalReduction>1</mechanicalReduction></transmission>
  <joint name="arm6_flange_joint" type="fixed">
    <parent link="arm6_wrist_3"/><child link="arm6_flange"/>
    <origin xyz="0 0 0.1"/>
  </joint>
</robot>
