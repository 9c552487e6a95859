#!/usr/bin/env bash
# Make the SROS2 keystore for the Causeway stack on the robot PC (apt ROS 2 Jazzy, whose Fast DDS
# has the security plugins; the PyPI wheels used in CI do not). One enclave per process, with the
# permissions of hardware_config/security/policy.xml (see causeway_ros/causeway_ros/security.py).
#
#   source /opt/ros/jazzy/setup.bash
#   scripts/make_keystore.sh [KEYSTORE_DIR]        # default ~/.ros/causeway_keystore
#
# Then, in every shell that starts a node or an operator verb (causeway bringup, causeway instruct,
# causeway arm, ros2 launch causeway_ros robot.launch.py):
#   export ROS_SECURITY_KEYSTORE=KEYSTORE_DIR ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce
# A process without an enclave of this keystore (causeway replay, another laptop) then cannot join
# the domain. Re-run after changing policy.xml (the test tests/integration/test_security_policy.py
# keeps the policy equal to what the nodes use); keep the keystore's private/ folder on the robot PC.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
keystore="${1:-$HOME/.ros/causeway_keystore}"
policy="$here/hardware_config/security/policy.xml"
command -v ros2 >/dev/null || { echo "make_keystore: no ros2 CLI (source /opt/ros/jazzy/setup.bash first)" >&2; exit 1; }
ros2 security --help >/dev/null 2>&1 || { echo "make_keystore: sros2 missing (apt install ros-jazzy-sros2)" >&2; exit 1; }
[ -d "$keystore" ] || ros2 security create_keystore "$keystore"
# generate_artifacts creates each enclave of the policy and signs its permissions from the policy
ros2 security generate_artifacts -k "$keystore" -p "$policy"
ros2 security list_enclaves "$keystore"
echo "export ROS_SECURITY_KEYSTORE=$keystore ROS_SECURITY_ENABLE=true ROS_SECURITY_STRATEGY=Enforce"
