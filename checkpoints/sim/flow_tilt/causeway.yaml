gain_profile: flow_tilt
