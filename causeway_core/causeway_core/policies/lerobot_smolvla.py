"""LeRobot SmolVLA adapter (flow matching, K = config.num_steps; paper Sec. IV-A).

SmolVLA's expert layers are not called as modules (``SmolVLMWithExpertModel.forward`` reaches into
their sub-modules), so the write site is each chosen expert layer's MLP,
``model.vlm_with_expert.lm_expert.layers[i].mlp``: its output is added to the residual to form the
layer output, so adding δ there equals h̃_L = h_L + 1_N δᵀ at that layer (Eq. 6). The expert's
suffix holds exactly the chunk_size action tokens (batch-first).

Decoding goes through the generic adapter (``predict_action_chunk.__wrapped__`` with frozen
weights); the prefix is recomputed per decode — correct, but without the π0.5 adapter's explicit
prefix-cache reuse. NOT exercised by CI: SmolVLA's constructor needs the SmolVLM2 config and
processor, which are not available offline here.
"""

from __future__ import annotations

from typing import Sequence

from causeway_core.policies.base import ActionUnnormalizer
from causeway_core.policies.lerobot_generic import LeRobotChunkPolicy, Preprocess
from causeway_core.write.site import WriteSite


def smolvla_write_site(policy, layers: Sequence[int]) -> WriteSite:
    n = len(policy.model.vlm_with_expert.lm_expert.layers)
    for i in layers:
        if not 0 <= i < n:
            raise ValueError(f"SmolVLA write site names expert layer {i}, but the expert has {n} layers")
    return WriteSite(
        layer_paths=tuple(f"model.vlm_with_expert.lm_expert.layers.{i}.mlp" for i in layers),
        token_axis=1,
        num_action_tokens=policy.config.chunk_size,
    )


class SmolVLAFrozenPolicy(LeRobotChunkPolicy):
    def __init__(self, policy, layers: Sequence[int] | None = None,
                 unnormalizer: ActionUnnormalizer | None = None, preprocess: Preprocess | None = None):
        n = len(policy.model.vlm_with_expert.lm_expert.layers)
        chosen = tuple(layers) if layers is not None else (n // 2,)
        super().__init__(
            policy,
            write_site=smolvla_write_site(policy, chosen),
            hidden_dim=policy.model.vlm_with_expert.expert_hidden_size,
            num_decoding_steps=policy.config.num_steps,
            unnormalizer=unnormalizer,
            preprocess=preprocess,
        )
