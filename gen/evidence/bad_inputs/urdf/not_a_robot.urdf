<robot_model name="probe"><link name="base"/></robot_model>
