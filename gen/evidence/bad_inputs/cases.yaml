# The malformed arm files and hostile URDFs that `hybridgen robustness` and tests/test_robustness.py
# feed to the readers. Each case is a file in arm/ or urdf/, or `generated` (made in
# hybridgen.evidence.robustness, for bytes a text file cannot hold or that are pure repetition):
#   invalid_utf8     bytes that are not UTF-8
#   empty            an empty file
#   too_many_joints  a valid arm of 13 joints, one more than the maximum
# Arm files: `field` is the field the message names ("" for the file as a whole) and `message` a
# fragment of it. URDFs are read with --base and --tip as given; `element` is what the message names.
arm_files:
- what: missing field
  file: missing_field.yaml
  field: joints[0].d
  message: missing required field
- what: unknown field, did-you-mean
  file: unknown_field_did_you_mean.yaml
  field: joints[0].alhpa
  message: did you mean 'alpha'
- what: unknown top-level field
  file: unknown_top_level_field.yaml
  field: tasks
  message: did you mean 'task'
- what: 'wrong type: text for a number'
  file: wrong_type_text_for_a_number.yaml
  field: joints[0].a
  message: only numbers, pi
- what: 'wrong type: boolean'
  file: wrong_type_boolean.yaml
  field: joints[0].a
  message: expected a number
- what: 'wrong type: list for a number'
  file: wrong_type_list_for_a_number.yaml
  field: joints[0].mass
  message: expected a single value
- what: 'wrong type: mapping for a list'
  file: wrong_type_mapping_for_a_list.yaml
  field: gravity
  message: expected a list
- what: wrong length
  file: wrong_length.yaml
  field: joints[0].com
  message: expected 3 numbers
- what: 'not finite: .inf'
  file: not_finite_inf.yaml
  field: joints[0].d
  message: not finite
- what: 'not finite: .nan'
  file: not_finite_nan.yaml
  field: joints[0].theta
  message: not finite
- what: negative mass
  file: negative_mass.yaml
  field: joints[0].mass
  message: must be >= 0
- what: negative armature
  file: negative_armature.yaml
  field: joints[1].armature
  message: must be >= 0
- what: inertia not positive semidefinite
  file: inertia_not_positive_semidefinite.yaml
  field: joints[0].inertia
  message: not positive semidefinite
- what: inertia violates the triangle inequality, strict_inertia
  file: triangle_inequality_strict_inertia.yaml
  field: joints[0].inertia
  message: triangle inequality
- what: rotational inertia without mass, strict_inertia
  file: rotational_inertia_without_mass_strict_inertia.yaml
  field: joints[0].inertia
  message: without mass has rotational inertia
- what: strict_inertia not a boolean
  file: strict_inertia_not_a_boolean.yaml
  field: strict_inertia
  message: expected true or false
- what: zero axis (urdf convention)
  file: zero_axis_urdf_convention.yaml
  field: joints[0].axis
  message: must be a unit vector
- what: limits on a continuous joint
  file: limits_on_a_continuous_joint.yaml
  field: joints[0].limits
  message: no limits
- what: DH field in a urdf-convention joint
  file: dh_field_in_a_urdf_convention_joint.yaml
  field: joints[0].alpha
  message: unknown field
- what: limits with min > max
  file: limits_with_min_max.yaml
  field: joints[0].limits
  message: min must be below max
- what: unknown convention
  file: unknown_convention.yaml
  field: convention
  message: 'not one of: standard, modified, urdf'
- what: unknown joint type
  file: unknown_joint_type.yaml
  field: joints[1].type
  message: 'not one of: revolute, prismatic'
- what: name not a C identifier
  file: name_not_a_c_identifier.yaml
  field: name
  message: not a valid C identifier
- what: name a C keyword
  file: name_a_c_keyword.yaml
  field: name
  message: not a valid C identifier
- what: empty task
  file: empty_task.yaml
  field: task
  message: at least one task row
- what: duplicate task rows
  file: duplicate_task_rows.yaml
  field: task
  message: duplicate rows
- what: unknown task row
  file: unknown_task_row.yaml
  field: task[2]
  message: not one of
- what: zero joints
  file: zero_joints.yaml
  field: joints
  message: 1 to 12 joints
- what: more joints than the maximum
  generated: too_many_joints
  field: joints
  message: 1 to 12 joints
- what: not YAML
  file: not_yaml.yaml
  field: ''
  message: not valid YAML
- what: not a mapping
  file: not_a_mapping.yaml
  field: ''
  message: expected a mapping
- what: empty file
  generated: empty
  field: ''
  message: the file is empty
- what: YAML bomb (aliases)
  file: yaml_bomb_aliases.yaml
  field: base.xyz
  message: aliases are not allowed
- what: expression importing code
  file: expression_importing_code.yaml
  field: joints[0].d
  message: only numbers
- what: expression with attribute access
  file: expression_with_attribute_access.yaml
  field: joints[0].d
  message: only numbers
- what: expression with a call
  file: expression_with_a_call.yaml
  field: joints[0].d
  message: only numbers
- what: expression with a power
  file: expression_with_a_power.yaml
  field: joints[0].d
  message: only numbers
- what: expression dividing by zero
  file: expression_dividing_by_zero.yaml
  field: joints[0].d
  message: division by zero
- what: binary garbage
  generated: invalid_utf8
  field: ''
  message: not UTF-8 text
- what: effort not positive
  file: effort_not_positive.yaml
  field: joints[1].effort
  message: must be > 0
- what: damping not positive
  file: damping_not_positive.yaml
  field: damping.lambda_max
  message: must be > 0
- what: unknown damping field
  file: unknown_damping_field.yaml
  field: damping.treshold
  message: did you mean 'threshold'
urdf_files:
- what: billion laughs (entity expansion)
  file: billion_laughs_entity_expansion.urdf
  base: base
  tip: lower
  element: <!DOCTYPE>
  message: refused
- what: external entity (file://)
  file: external_entity_file.urdf
  base: base
  tip: lower
  element: <!DOCTYPE>
  message: refused
- what: external entity (http)
  file: external_entity_http.urdf
  base: base
  tip: lower
  element: <!DOCTYPE>
  message: refused
- what: external DTD
  file: external_dtd.urdf
  base: base
  tip: lower
  element: <!DOCTYPE>
  message: refused
- what: malformed XML
  file: malformed_xml.urdf
  base: base
  tip: lower
  element: ''
  message: not well-formed XML
- what: not a robot
  file: not_a_robot.urdf
  base: base
  tip: lower
  element: <robot_model>
  message: root element must be <robot>
- what: missing base link
  file: base.urdf
  base: nowhere
  tip: lower
  element: --base nowhere
  message: no link of that name
- what: missing tip link
  file: base.urdf
  base: base
  tip: nowhere
  element: --tip nowhere
  message: no link of that name
- what: tip not below the base
  file: base.urdf
  base: lower
  tip: upper
  element: --tip upper
  message: is not below the base
- what: a link with two parents
  file: a_link_with_two_parents.urdf
  base: base
  tip: lower
  element: link 'lower'
  message: has two parents
- what: a loop of joints
  file: a_loop_of_joints.urdf
  base: base
  tip: lower
  element: link '
  message: its own ancestor
- what: joint to an unknown link
  file: joint_to_an_unknown_link.urdf
  base: base
  tip: lower
  element: joint 'elbow' <child>
  message: no link named 'lowr'
- what: 'not finite: nan'
  file: not_finite_nan.urdf
  base: base
  tip: lower
  element: joint 'elbow' <origin>
  message: not finite
- what: 'not finite: inf'
  file: not_finite_inf.urdf
  base: base
  tip: lower
  element: link 'lower' <inertial> <mass>
  message: not finite
- what: not a number
  file: not_a_number.urdf
  base: base
  tip: lower
  element: link 'lower' <inertial> <inertia>
  message: not a list of numbers
- what: zero axis
  file: zero_axis.urdf
  base: base
  tip: lower
  element: joint 'elbow' <axis>
  message: the axis is zero
- what: floating joint in the chain
  file: floating_joint_in_the_chain.urdf
  base: base
  tip: lower
  element: joint 'elbow'
  message: floating joint cannot be part of the arm
- what: planar joint in the chain
  file: planar_joint_in_the_chain.urdf
  base: base
  tip: lower
  element: joint 'elbow'
  message: planar joint cannot be part of the arm
- what: mimic joint in the chain
  file: mimic_joint_in_the_chain.urdf
  base: base
  tip: lower
  element: joint 'elbow' <mimic>
  message: mimic joint cannot be part of the arm
- what: unknown joint type
  file: unknown_joint_type.urdf
  base: base
  tip: lower
  element: joint 'elbow'
  message: type 'ball' is not one of
- what: negative mass
  file: negative_mass.urdf
  base: base
  tip: lower
  element: link 'lower' <inertial> <mass>
  message: negative mass
- what: inertia not positive semidefinite
  file: inertia_not_positive_semidefinite.urdf
  base: base
  tip: lower
  element: joints[1].inertia
  message: not positive semidefinite
- what: binary garbage
  generated: invalid_utf8
  base: base
  tip: lower
  element: ''
  message: not well-formed XML
