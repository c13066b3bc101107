<?xml version="1.0"?>
<!DOCTYPE robot [
<!ENTITY x SYSTEM "file:///etc/passwd">
]>
<robot name="&x;"><link name="base"/></robot>
