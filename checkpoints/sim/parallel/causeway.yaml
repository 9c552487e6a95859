gain_profile: parallel
