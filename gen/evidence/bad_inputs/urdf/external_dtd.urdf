<?xml version="1.0"?>
<!DOCTYPE robot SYSTEM "file:///etc/robot.dtd">
<robot name="probe"><link name="base"/></robot>
