<?xml version="1.0"?>
<!DOCTYPE robot [
<!ENTITY x SYSTEM "http://example.invalid/robot.xml">
]>
<robot name="&x;"><link name="base"/></robot>
