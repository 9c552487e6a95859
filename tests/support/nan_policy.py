"""A bundle adapter whose policy decodes NaN chunks (a broken model), for the node's fault tests.

Used through a bundle's ``causeway.yaml`` (``adapter: support.nan_policy:nan_decoder``): the
real SimVLA adapter with its decoder output multiplied by NaN.
"""


def nan_decoder(path, device="cpu"):
    from causeway_core.policies.sim_vla.loading import frozen_sim_vla

    policy = frozen_sim_vla(path, device=device)
    real = policy.decode_from

    def decode_from(ctx):
        return real(ctx) * float("nan")

    policy.decode_from = decode_from
    return policy
