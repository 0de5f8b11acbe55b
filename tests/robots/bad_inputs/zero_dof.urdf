<?xml version="1.0"?>
<robot name="brick">
  <link name="base"/>
  <link name="tool"/>
  <joint name="weld" type="fixed">
    <parent link="base"/>
    <child link="tool"/>
  </joint>
</robot>
