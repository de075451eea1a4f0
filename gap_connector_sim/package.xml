<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>gap_connector_sim</name>
  <version>0.1.0</version>
  <description>The embedded MuJoCo tabletop simulator of gap: a Franka-class arm, cameras, task families and the robot.* and sim.* tools.</description>
  <maintainer email="gap@example.invalid">gap developers</maintainer>
  <license>Apache-2.0</license>

  <depend>gap_core</depend>
  <depend>gap_kinematics</depend>
  <depend>gap_ros</depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
