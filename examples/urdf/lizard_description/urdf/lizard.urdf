<?xml version="1.0"?>
<!-- modgait example: a small quadruped described as URDF: four legs, meshes, a tail -->
<robot name="lizard">
  <link name="body"><inertial><origin xyz="0 0 0"/><mass value="2.0"/><inertia ixx="0.0048" iyy="0.018" izz="0.021" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="package://lizard_description/meshes/body.obj"/></geometry></visual>
    <collision><geometry><mesh filename="package://lizard_description/meshes/body.obj"/></geometry></collision></link>
  <joint name="fl_hip_roll" type="revolute"><parent link="body"/><child link="fl_hip"/>
    <origin xyz="0.13 0.08 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="12" velocity="30"/></joint>
  <link name="fl_hip"><inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.035" length="0.05"/></geometry></collision>
  </link>
  <joint name="fl_hip_pitch" type="revolute"><parent link="fl_hip"/><child link="fl_thigh"/>
    <origin xyz="0 0.05 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="12" velocity="30"/>
  </joint>
  <link name="fl_thigh"><inertial><origin xyz="0 0 -0.1"/><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="4e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://lizard_description/meshes/thigh.stl"/></geometry></collision></link>
  <joint name="fl_knee" type="revolute"><parent link="fl_thigh"/><child link="fl_calf"/>
    <origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.6" upper="2.6" effort="12" velocity="30"/></joint>
  <link name="fl_calf"><inertial><origin xyz="0 0 -0.1"/><mass value="0.25"/><inertia ixx="0.0008" iyy="0.0008" izz="2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.1"/><geometry><box size="0.02 0.02 0.16"/></geometry></collision></link>
  <joint name="fl_foot_fixed" type="fixed"><parent link="fl_calf"/><child link="fl_foot"/>
    <origin xyz="0 0 -0.2"/></joint>
  <link name="fl_foot"><inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="1e-05" iyy="1e-05" izz="1e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="fr_hip_roll" type="revolute"><parent link="body"/><child link="fr_hip"/>
    <origin xyz="0.13 -0.08 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="12" velocity="30"/></joint>
  <link name="fr_hip"><inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.035" length="0.05"/></geometry></collision>
  </link>
  <joint name="fr_hip_pitch" type="revolute"><parent link="fr_hip"/><child link="fr_thigh"/>
    <origin xyz="0 -0.05 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="12" velocity="30"/>
  </joint>
  <link name="fr_thigh"><inertial><origin xyz="0 0 -0.1"/><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="4e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://lizard_description/meshes/thigh.stl"/></geometry></collision></link>
  <joint name="fr_knee" type="revolute"><parent link="fr_thigh"/><child link="fr_calf"/>
    <origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.6" upper="2.6" effort="12" velocity="30"/></joint>
  <link name="fr_calf"><inertial><origin xyz="0 0 -0.1"/><mass value="0.25"/><inertia ixx="0.0008" iyy="0.0008" izz="2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.1"/><geometry><box size="0.02 0.02 0.16"/></geometry></collision></link>
  <joint name="fr_foot_fixed" type="fixed"><parent link="fr_calf"/><child link="fr_foot"/>
    <origin xyz="0 0 -0.2"/></joint>
  <link name="fr_foot"><inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="1e-05" iyy="1e-05" izz="1e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="hl_hip_roll" type="revolute"><parent link="body"/><child link="hl_hip"/>
    <origin xyz="-0.13 0.08 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="12" velocity="30"/></joint>
  <link name="hl_hip"><inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.035" length="0.05"/></geometry></collision>
  </link>
  <joint name="hl_hip_pitch" type="revolute"><parent link="hl_hip"/><child link="hl_thigh"/>
    <origin xyz="0 0.05 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="12" velocity="30"/>
  </joint>
  <link name="hl_thigh"><inertial><origin xyz="0 0 -0.1"/><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="4e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://lizard_description/meshes/thigh.stl"/></geometry></collision></link>
  <joint name="hl_knee" type="revolute"><parent link="hl_thigh"/><child link="hl_calf"/>
    <origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.6" upper="2.6" effort="12" velocity="30"/></joint>
  <link name="hl_calf"><inertial><origin xyz="0 0 -0.1"/><mass value="0.25"/><inertia ixx="0.0008" iyy="0.0008" izz="2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.1"/><geometry><box size="0.02 0.02 0.16"/></geometry></collision></link>
  <joint name="hl_foot_fixed" type="fixed"><parent link="hl_calf"/><child link="hl_foot"/>
    <origin xyz="0 0 -0.2"/></joint>
  <link name="hl_foot"><inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="1e-05" iyy="1e-05" izz="1e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="hr_hip_roll" type="revolute"><parent link="body"/><child link="hr_hip"/>
    <origin xyz="-0.13 -0.08 0"/><axis xyz="1 0 0"/><limit lower="-0.8" upper="0.8" effort="12" velocity="30"/></joint>
  <link name="hr_hip"><inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.035" length="0.05"/></geometry></collision>
  </link>
  <joint name="hr_hip_pitch" type="revolute"><parent link="hr_hip"/><child link="hr_thigh"/>
    <origin xyz="0 -0.05 0"/><axis xyz="0 1 0"/><limit lower="-2.5" upper="2.5" effort="12" velocity="30"/>
  </joint>
  <link name="hr_thigh"><inertial><origin xyz="0 0 -0.1"/><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="4e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><mesh filename="package://lizard_description/meshes/thigh.stl"/></geometry></collision></link>
  <joint name="hr_knee" type="revolute"><parent link="hr_thigh"/><child link="hr_calf"/>
    <origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/><limit lower="-2.6" upper="2.6" effort="12" velocity="30"/></joint>
  <link name="hr_calf"><inertial><origin xyz="0 0 -0.1"/><mass value="0.25"/><inertia ixx="0.0008" iyy="0.0008" izz="2e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.1"/><geometry><box size="0.02 0.02 0.16"/></geometry></collision></link>
  <joint name="hr_foot_fixed" type="fixed"><parent link="hr_calf"/><child link="hr_foot"/>
    <origin xyz="0 0 -0.2"/></joint>
  <link name="hr_foot"><inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="1e-05" iyy="1e-05" izz="1e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry></collision></link>
  <joint name="tail_joint" type="revolute"><parent link="body"/><child link="tail"/>
    <origin xyz="-0.16 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="5" velocity="10"/></joint>
  <link name="tail"><inertial><origin xyz="-0.08 0 0"/><mass value="0.1"/><inertia ixx="1e-05" iyy="0.0002" izz="0.0002" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="-0.08 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.01" length="0.16"/></geometry>
    </collision></link>
</robot>
