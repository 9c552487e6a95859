"""Bundle adapters whose policy misbehaves (a broken model), for the node's fault tests.

Used through a bundle's ``causeway.yaml`` (``adapter: support.nan_policy:<name>``), each the real
SimVLA adapter with its decoder changed:

* ``nan_decoder``: every chunk NaN;
* ``raising_decoder``: the first :data:`RAISES` decodes raise ``RuntimeError`` (a CUDA error, a
  bug), the later ones are the real decoder's;
* ``slow_decoder``: every decode takes :data:`SLOW_S` more (a loaded GPU), longer than a chunk of
  8 actions at 10 Hz lasts.
"""

import time

RAISES = 3
SLOW_S = 1.5


def _sim_vla(path, device):
    from causeway_core.policies.sim_vla.loading import frozen_sim_vla

    return frozen_sim_vla(path, device=device)


def nan_decoder(path, device="cpu"):
    policy = _sim_vla(path, device)
    real = policy.decode_from

    def decode_from(ctx):
        return real(ctx) * float("nan")

    policy.decode_from = decode_from
    return policy


def raising_decoder(path, device="cpu"):
    policy = _sim_vla(path, device)
    real = policy.decode_from
    calls = {"n": 0}

    def decode_from(ctx):
        calls["n"] += 1
        if calls["n"] <= RAISES:
            raise RuntimeError(f"injected decode failure {calls['n']} of {RAISES}")
        return real(ctx)

    policy.decode_from = decode_from
    return policy


def slow_decoder(path, device="cpu"):
    policy = _sim_vla(path, device)
    real = policy.decode_from

    def decode_from(ctx):
        time.sleep(SLOW_S)
        return real(ctx)

    policy.decode_from = decode_from
    return policy
