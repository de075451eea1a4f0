<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gap_tools</name>
  <version>0.1.0</version>
  <description>In-process Rust implementations of the shipped tool bundles of gap (skills/tools/*): geometry.</description>
  <maintainer email="gap@example.invalid">gap developers</maintainer>
  <license>Apache-2.0</license>

  <depend>gap_core</depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
