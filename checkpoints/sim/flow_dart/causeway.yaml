gain_profile: flow
