<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gap_kinematics</name>
  <version>0.1.0</version>
  <description>URDF serial chains for gap: forward kinematics, geometric Jacobian and damped-least-squares IK in the chain's base frame, used by the simulator connector and the real connector.</description>
  <maintainer email="gap@example.invalid">gap developers</maintainer>
  <license>Apache-2.0</license>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
