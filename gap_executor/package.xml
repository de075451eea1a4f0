<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gap_executor</name>
  <version>0.1.0</version>
  <description>gap graph executor: workflow v3, validation, super-step execution, Rhai scripts, traces; run_graph.</description>
  <maintainer email="gap@example.invalid">gap developers</maintainer>
  <license>Apache-2.0</license>

  <depend>gap_core</depend>
  <depend>gap_tools</depend>
  <depend>gap_connector_sim</depend>
  <depend>gap_ros</depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
