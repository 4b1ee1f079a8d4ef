<?xml version="1.0"?>
<!-- Kinova Gen3 7-DOF arm, no vision module.
     Source: github.com/Kinovarobotics/ros_kortex,
       kortex_description/arms/gen3/7dof/urdf/GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12.urdf
       (stored version at commit 085b694280a77eb7be14ff2af86958ba18b633cf), BSD 3-Clause, see LICENSE.
     Changes: <visual> and <collision> elements removed (they reference STL meshes); the robot
     element's version="1.0" attribute dropped; this comment and the XML declaration added;
     elements reordered so each joint precedes its child link.
     Every <origin>, <axis>, <limit> and <inertial> value is as in the source file (the source is
     plain URDF, no xacro). joint_1, joint_3, joint_5 and joint_7 are continuous (no position
     limits) in the source. Tip: end_effector_link (fixed to bracelet_link, the flange). -->
<robot name="GEN3-7DOF-NOVISION_FOR_URDF_ARM_V12">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.000648 -0.000166 0.084487" rpy="0 0 0" />
      <mass value="1.697" />
      <inertia ixx="0.004622" ixy="9E-06" ixz="6E-05" iyy="0.004495" iyz="9E-06" izz="0.002079" />
    </inertial>
  </link>
  <joint name="joint_1" type="continuous">
    <origin xyz="0 0 0.15643" rpy="3.1416 2.7629E-18 -4.9305E-36" />
    <parent link="base_link" />
    <child link="shoulder_link" />
    <axis xyz="0 0 1" />
    <limit effort="39" velocity="1.3963" />
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="-2.3E-05 -0.010364 -0.07336" rpy="0 0 0" />
      <mass value="1.377" />
      <inertia ixx="0.00457" ixy="1E-06" ixz="2E-06" iyy="0.004831" iyz="0.000448" izz="0.001409" />
    </inertial>
  </link>
  <joint name="joint_2" type="revolute">
    <origin xyz="0 0.005375 -0.12838" rpy="1.5708 2.1343E-17 -1.1102E-16" />
    <parent link="shoulder_link" />
    <child link="half_arm_1_link" />
    <axis xyz="0 0 1" />
    <limit lower="-2.24" upper="2.24" effort="39" velocity="1.3963" />
  </joint>
  <link name="half_arm_1_link">
    <inertial>
      <origin xyz="-4.4E-05 -0.09958 -0.013278" rpy="0 0 0" />
      <mass value="1.163" />
      <inertia ixx="0.011088" ixy="5E-06" ixz="0" iyy="0.001072" iyz="-0.000691" izz="0.011255" />
    </inertial>
  </link>
  <joint name="joint_3" type="continuous">
    <origin xyz="0 -0.21038 -0.006375" rpy="-1.5708 1.2326E-32 -2.9122E-16" />
    <parent link="half_arm_1_link" />
    <child link="half_arm_2_link" />
    <axis xyz="0 0 1" />
    <limit effort="39" velocity="1.3963" />
  </joint>
  <link name="half_arm_2_link">
    <inertial>
      <origin xyz="-4.4E-05 -0.006641 -0.117892" rpy="0 0 0" />
      <mass value="1.163" />
      <inertia ixx="0.010932" ixy="0" ixz="-7E-06" iyy="0.011127" iyz="0.000606" izz="0.001043" />
    </inertial>
  </link>
  <joint name="joint_4" type="revolute">
    <origin xyz="0 0.006375 -0.21038" rpy="1.5708 -6.6954E-17 -1.6653E-16" />
    <parent link="half_arm_2_link" />
    <child link="forearm_link" />
    <axis xyz="0 0 1" />
    <limit lower="-2.57" upper="2.57" effort="39" velocity="1.3963" />
  </joint>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-1.8E-05 -0.075478 -0.015006" rpy="0 0 0" />
      <mass value="0.93" />
      <inertia ixx="0.008147" ixy="-1E-06" ixz="0" iyy="0.000631" iyz="-0.0005" izz="0.008316" />
    </inertial>
  </link>
  <joint name="joint_5" type="continuous">
    <origin xyz="0 -0.20843 -0.006375" rpy="-1.5708 2.2204E-16 -6.373E-17" />
    <parent link="forearm_link" />
    <child link="spherical_wrist_1_link" />
    <axis xyz="0 0 1" />
    <limit effort="9" velocity="1.2218" />
  </joint>
  <link name="spherical_wrist_1_link">
    <inertial>
      <origin xyz="1E-06 -0.009432 -0.063883" rpy="0 0 0" />
      <mass value="0.678" />
      <inertia ixx="0.001596" ixy="0" ixz="0" iyy="0.001607" iyz="0.000256" izz="0.000399" />
    </inertial>
  </link>
  <joint name="joint_6" type="revolute">
    <origin xyz="0 0.00017505 -0.10593" rpy="1.5708 9.2076E-28 -8.2157E-15" />
    <parent link="spherical_wrist_1_link" />
    <child link="spherical_wrist_2_link" />
    <axis xyz="0 0 1" />
    <limit lower="-2.09" upper="2.09" effort="9" velocity="1.2218" />
  </joint>
  <link name="spherical_wrist_2_link">
    <inertial>
      <origin xyz="1E-06 -0.045483 -0.00965" rpy="0 0 0" />
      <mass value="0.678" />
      <inertia ixx="0.001641" ixy="0" ixz="0" iyy="0.00041" iyz="-0.000278" izz="0.001641" />
    </inertial>
  </link>
  <joint name="joint_7" type="continuous">
    <origin xyz="0 -0.10593 -0.00017505" rpy="-1.5708 -5.5511E-17 9.6396E-17" />
    <parent link="spherical_wrist_2_link" />
    <child link="bracelet_link" />
    <axis xyz="0 0 1" />
    <limit effort="9" velocity="1.2218" />
  </joint>
  <link name="bracelet_link">
    <inertial>
      <origin xyz="-9.3E-05 0.000132 -0.022905" rpy="0 0 0" />
      <mass value="0.364" />
      <inertia ixx="0.000214" ixy="0" ixz="1E-06" iyy="0.000223" iyz="-2E-06" izz="0.00024" />
    </inertial>
  </link>
  <joint name="end_effector" type="fixed">
    <origin xyz="0 0 -0.0615250000000001" rpy="3.14159265358979 1.09937075168372E-32 0" />
    <parent link="bracelet_link" />
    <child link="end_effector_link" />
    <axis xyz="0 0 0" />
  </joint>
  <link name="end_effector_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0" />
      <mass value="0" />
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0" />
    </inertial>
  </link>
</robot>
