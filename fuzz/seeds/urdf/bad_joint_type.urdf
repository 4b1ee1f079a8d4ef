<?xml version="1.0"?>
<robot name="ball">
  <link name="a"/>
  <link name="b"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
  <joint name="j1" type="ballsocket"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint>
</robot>
