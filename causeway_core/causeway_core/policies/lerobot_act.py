"""LeRobot ACT adapter (parallel decoding, K = 1; paper Sec. IV-A: "for a parallel-decoding head,
K = 1 and Eq. 7 reduces to a single forward pass").

Write site: ACT decoder layers ``model.decoder.layers[i]``; their outputs are sequence-first
(chunk, B, D), every token is an action query (N = chunk_size).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

from causeway_core.policies.base import ActionUnnormalizer
from causeway_core.policies.lerobot_generic import LeRobotChunkPolicy, Preprocess
from causeway_core.write.site import WriteSite


def act_write_site(policy, layers: Sequence[int] | None = None) -> WriteSite:
    """Decoder layers ``layers`` (default: the last one) of an ACTPolicy, sequence-first tokens."""
    n = len(policy.model.decoder.layers)
    chosen = tuple(layers) if layers is not None else (n - 1,)
    for i in chosen:
        if not -n <= i < n:
            raise ValueError(f"ACT write site names decoder layer {i}, but the decoder has {n} layers")
    paths = tuple(f"model.decoder.layers.{i % n}" for i in chosen)
    return WriteSite(layer_paths=paths, token_axis=0, num_action_tokens=policy.config.chunk_size)


class ACTFrozenPolicy(LeRobotChunkPolicy):
    def __init__(
        self,
        policy,
        layers: Sequence[int] | None = None,
        unnormalizer: ActionUnnormalizer | None = None,
        preprocess: Preprocess | None = None,
    ):
        super().__init__(
            policy,
            write_site=act_write_site(policy, layers),
            hidden_dim=policy.config.dim_model,
            num_decoding_steps=1,
            unnormalizer=unnormalizer,
            preprocess=preprocess,
        )

    @classmethod
    def from_pretrained(cls, checkpoint_dir: str | Path, layers: Sequence[int] | None = None, device: str = "cpu"):
        """Load a user's fine-tuned ACT checkpoint directory offline, with its postprocessor stats."""
        from lerobot.policies.act.modeling_act import ACTPolicy

        from causeway_core.policies.lerobot_pi05 import load_unnormalizer

        policy = ACTPolicy.from_pretrained(str(checkpoint_dir), local_files_only=True)
        policy.to(device)
        return cls(policy, layers=layers, unnormalizer=load_unnormalizer(checkpoint_dir, policy.config))
