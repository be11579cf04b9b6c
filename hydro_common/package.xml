<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hydro_common</name>
  <version>0.1.0</version>
  <description>The ground floor of hydro: its errors, the safe YAML loader and the heel's IMU convention. Imports no ROS and nothing of hydro.</description>
  <maintainer email="dev@hydro.local">hydro developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-yaml</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
