<?xml version="1.0" encoding="UTF-8"?>
<!-- SROS2 access control for the Causeway stack on the robot PC (policy.xsd 0.2.0).
     One enclave per process (causeway_ros/security.py ENCLAVES); each profile grants exactly the
     topics a node publishes / subscribes and the services it serves (reply) / calls (request),
     fully qualified; everything else is denied. tests/integration/test_security_policy.py checks
     it against the graph the nodes create. Make the keystore with scripts/make_keystore.sh.
     Not covered: xarm_ros2's own nodes (controller_manager, its controllers), which need their
     enclaves from UFACTORY's launch files; `causeway replay` has no enclave on purpose: on a
     secured domain it cannot publish at all. -->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/causeway/policy_node">
      <profiles>
        <profile ns="/" node="policy_node">
          <topics publish="ALLOW">
            <topic>/causeway/status</topic>
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
            <topic>/xarm6_traj_controller/joint_trajectory</topic>
            <topic>/xarm_gripper_traj_controller/joint_trajectory</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/camera/front/image_raw</topic>
            <topic>/camera/wrist/image_raw</topic>
            <topic>/causeway/instruction</topic>
            <topic>/causeway/objects</topic>
            <topic>/diagnostics</topic>
            <topic>/joint_states</topic>
          </topics>
          <services reply="ALLOW">
            <service>/policy_node/describe_parameters</service>
            <service>/policy_node/get_parameter_types</service>
            <service>/policy_node/get_parameters</service>
            <service>/policy_node/get_type_description</service>
            <service>/policy_node/list_parameters</service>
            <service>/policy_node/resume</service>
            <service>/policy_node/set_parameters</service>
            <service>/policy_node/set_parameters_atomically</service>
            <service>/policy_node/stop</service>
          </services>
          <!-- gripper_interface: action (xarm_ros2); trajectory (the own driver) publishes
               /xarm_gripper_traj_controller/joint_trajectory above instead -->
          <actions call="ALLOW">
            <action>/xarm_gripper/gripper_action</action>
          </actions>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/causeway/xarm_driver">
      <profiles>
        <profile ns="/" node="xarm_driver">
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>/joint_states</topic>
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
            <topic>/xarm_driver/transition_event</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/xarm6_traj_controller/joint_trajectory</topic>
            <topic>/xarm_gripper_traj_controller/joint_trajectory</topic>
          </topics>
          <services reply="ALLOW">
            <service>/xarm_driver/change_state</service>
            <service>/xarm_driver/describe_parameters</service>
            <service>/xarm_driver/get_available_states</service>
            <service>/xarm_driver/get_available_transitions</service>
            <service>/xarm_driver/get_parameter_types</service>
            <service>/xarm_driver/get_parameters</service>
            <service>/xarm_driver/get_state</service>
            <service>/xarm_driver/get_transition_graph</service>
            <service>/xarm_driver/get_type_description</service>
            <service>/xarm_driver/list_parameters</service>
            <service>/xarm_driver/set_parameters</service>
            <service>/xarm_driver/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/causeway/recorder">
      <profiles>
        <profile ns="/" node="causeway_recorder">
          <topics publish="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/camera/front/camera_info</topic>
            <topic>/camera/front/image_raw</topic>
            <topic>/camera/wrist/camera_info</topic>
            <topic>/camera/wrist/image_raw</topic>
            <topic>/causeway/instruction</topic>
            <topic>/causeway/objects</topic>
            <topic>/causeway/status</topic>
            <topic>/clock</topic>
            <topic>/joint_states</topic>
            <topic>/xarm6_traj_controller/joint_trajectory</topic>
            <topic>/xarm_gripper_traj_controller/joint_trajectory</topic>
          </topics>
          <services reply="ALLOW">
            <service>/causeway_recorder/describe_parameters</service>
            <service>/causeway_recorder/get_parameter_types</service>
            <service>/causeway_recorder/get_parameters</service>
            <service>/causeway_recorder/get_type_description</service>
            <service>/causeway_recorder/list_parameters</service>
            <service>/causeway_recorder/set_parameters</service>
            <service>/causeway_recorder/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/causeway/scene_publisher">
      <profiles>
        <profile ns="/" node="scene_publisher">
          <topics publish="ALLOW">
            <topic>/causeway/objects</topic>
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <services reply="ALLOW">
            <service>/scene_publisher/describe_parameters</service>
            <service>/scene_publisher/get_parameter_types</service>
            <service>/scene_publisher/get_parameters</service>
            <service>/scene_publisher/get_type_description</service>
            <service>/scene_publisher/list_parameters</service>
            <service>/scene_publisher/set_parameters</service>
            <service>/scene_publisher/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/causeway/tag_localizer">
      <profiles>
        <profile ns="/" node="tag_localizer">
          <topics publish="ALLOW">
            <topic>/camera/front/camera_info</topic>
            <topic>/camera/wrist/camera_info</topic>
            <topic>/causeway/objects</topic>
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/camera/front/camera_info</topic>
            <topic>/camera/front/image_raw</topic>
            <topic>/camera/wrist/camera_info</topic>
            <topic>/camera/wrist/image_raw</topic>
            <topic>/joint_states</topic>
          </topics>
          <services reply="ALLOW">
            <service>/tag_localizer/describe_parameters</service>
            <service>/tag_localizer/get_parameter_types</service>
            <service>/tag_localizer/get_parameters</service>
            <service>/tag_localizer/get_type_description</service>
            <service>/tag_localizer/list_parameters</service>
            <service>/tag_localizer/set_parameters</service>
            <service>/tag_localizer/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/causeway/status_monitor">
      <profiles>
        <profile ns="/" node="causeway_status_monitor">
          <topics publish="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/causeway/status</topic>
          </topics>
          <services reply="ALLOW">
            <service>/causeway_status_monitor/describe_parameters</service>
            <service>/causeway_status_monitor/get_parameter_types</service>
            <service>/causeway_status_monitor/get_parameters</service>
            <service>/causeway_status_monitor/get_type_description</service>
            <service>/causeway_status_monitor/list_parameters</service>
            <service>/causeway_status_monitor/set_parameters</service>
            <service>/causeway_status_monitor/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/causeway/operator">
      <profiles>
        <profile ns="/" node="causeway_instruct">
          <topics publish="ALLOW">
            <topic>/causeway/instruction</topic>
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/causeway/status</topic>
          </topics>
          <services reply="ALLOW">
            <service>/causeway_instruct/describe_parameters</service>
            <service>/causeway_instruct/get_parameter_types</service>
            <service>/causeway_instruct/get_parameters</service>
            <service>/causeway_instruct/get_type_description</service>
            <service>/causeway_instruct/list_parameters</service>
            <service>/causeway_instruct/set_parameters</service>
            <service>/causeway_instruct/set_parameters_atomically</service>
          </services>
        </profile>
        <profile ns="/" node="causeway_arm">
          <topics publish="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>/causeway_arm/describe_parameters</service>
            <service>/causeway_arm/get_parameter_types</service>
            <service>/causeway_arm/get_parameters</service>
            <service>/causeway_arm/get_type_description</service>
            <service>/causeway_arm/list_parameters</service>
            <service>/causeway_arm/set_parameters</service>
            <service>/causeway_arm/set_parameters_atomically</service>
          </services>
          <services request="ALLOW">
            <service>/xarm_driver/change_state</service>
            <service>/xarm_driver/get_state</service>
          </services>
        </profile>
        <profile ns="/" node="causeway_scene_teach">
          <topics publish="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/joint_states</topic>
          </topics>
          <services reply="ALLOW">
            <service>/causeway_scene_teach/describe_parameters</service>
            <service>/causeway_scene_teach/get_parameter_types</service>
            <service>/causeway_scene_teach/get_parameters</service>
            <service>/causeway_scene_teach/get_type_description</service>
            <service>/causeway_scene_teach/list_parameters</service>
            <service>/causeway_scene_teach/set_parameters</service>
            <service>/causeway_scene_teach/set_parameters_atomically</service>
          </services>
        </profile>
        <profile ns="/" node="causeway_calibrate">
          <topics publish="ALLOW">
            <topic>/parameter_events</topic>
            <topic>/rosout</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>/camera/front/camera_info</topic>
            <topic>/camera/front/image_raw</topic>
            <topic>/camera/wrist/camera_info</topic>
            <topic>/camera/wrist/image_raw</topic>
            <topic>/joint_states</topic>
          </topics>
          <services reply="ALLOW">
            <service>/causeway_calibrate/describe_parameters</service>
            <service>/causeway_calibrate/get_parameter_types</service>
            <service>/causeway_calibrate/get_parameters</service>
            <service>/causeway_calibrate/get_type_description</service>
            <service>/causeway_calibrate/list_parameters</service>
            <service>/causeway_calibrate/set_parameters</service>
            <service>/causeway_calibrate/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
