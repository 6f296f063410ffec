<robot name="r"><link name="a"/><joint name="j" type="revolute"><parent link="a"/><child link="a"/></joint></robot>
