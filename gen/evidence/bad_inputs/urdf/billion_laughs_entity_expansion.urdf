<?xml version="1.0"?>
<!DOCTYPE robot [
<!ENTITY a "aaaaaaaaaa">
<!ENTITY b "&a;&a;&a;&a;&a;&a;">
]>
<robot name="&b;"><link name="base"/></robot>
