gain_profile: diffusion
