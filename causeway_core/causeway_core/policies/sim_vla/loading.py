"""Load a trained sim VLA checkpoint, and wrap it in the write engine's generic LeRobot adapter.

``load_sim_vla(path)`` → (policy, preprocessor, postprocessor) from a ``causeway train`` output
folder (``save_pretrained`` files + LeRobot processor JSON/stats + the instruction-embedding cache).

``frozen_sim_vla(path)`` → :class:`causeway_core.policies.lerobot_generic.LeRobotChunkPolicy`: the
generic adapter with no special case — write site = the policy's declared decoder block(s)
(``SimVLAPolicy.write_site``; Eq. 6), K = the head's decoding steps, D = ``dim_action``, the
checkpoint's own preprocessor as ``preprocess`` and its UnnormalizerProcessorStep as unnormaliser;
the context encoder (``SimVLAPolicy.context``) runs once per inference step and every decode
reuses it (``SimVLAModel.decode``), as π0.5's adapter reuses its VLM prefix.

Observation dict for both: ``observation.images.front`` / ``.wrist`` float (3, H, W) in [0, 1] and
``observation.state`` (7,) = joints (rad) + gripper closure (causeway_core.observation layout),
with or without a leading batch axis.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import torch

from causeway_core.policies.sim_vla.configuration_sim_vla import SimVLAConfig
from causeway_core.policies.sim_vla.instruction_encoder import SHARED_INSTRUCTION_ENCODER
from causeway_core.policies.sim_vla.modeling_sim_vla import SimVLAPolicy


@dataclass
class LoadedSimVLA:
    policy: SimVLAPolicy
    preprocessor: Any
    postprocessor: Any

    def batch(self, obs: Mapping[str, Any], instruction: str) -> dict:
        """Preprocessed model batch (normalised state, device, batch axis, ``task``)."""
        return sim_vla_batch(self.policy, self.preprocessor, obs, instruction)

    @torch.no_grad()
    def chunk(self, obs: Mapping[str, Any], instruction: str) -> torch.Tensor:
        """Unnormalised chunk (B, H, 7) in DESIGN.md §6 units."""
        return self.postprocessor(self.policy.predict_action_chunk(self.batch(obs, instruction)))


def sim_vla_batch(policy: SimVLAPolicy, preprocessor, obs: Mapping[str, Any], instruction: str | None) -> dict:
    if not isinstance(obs, Mapping) or not obs:
        raise ValueError("observation is empty")
    if instruction is None or not str(instruction).strip():
        raise ValueError("the sim VLA policy needs an instruction string")
    raw = {}
    for key in policy.config.input_features:
        if key not in obs:
            raise ValueError(f"observation is missing {key!r} (policy inputs: {sorted(policy.config.input_features)})")
        value = torch.as_tensor(obs[key], dtype=torch.float32)
        if not torch.isfinite(value).all():
            raise ValueError(f"observation {key!r} contains NaN/inf")
        raw[key] = value
    raw["task"] = str(instruction)
    return preprocessor(raw)


def load_sim_vla(path: str | Path, device: str = "cpu") -> LoadedSimVLA:
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.processor.converters import policy_action_to_transition, transition_to_policy_action

    path = Path(path)
    if not (path / "config.json").is_file():
        raise FileNotFoundError(f"{path} is not a sim VLA checkpoint (no config.json)")
    config = SimVLAConfig.from_pretrained(path)
    if not isinstance(config, SimVLAConfig):
        raise ValueError(f"{path} holds a {type(config).__name__}, not a causeway_sim_vla config")
    config.device = device
    policy = SimVLAPolicy.from_pretrained(path, config=config)
    emb = path / "instruction_embeddings.json"
    if emb.is_file():
        SHARED_INSTRUCTION_ENCODER.load(emb)
    overrides = {"device_processor": {"device": device}}
    pre = PolicyProcessorPipeline.from_pretrained(path, config_filename="policy_preprocessor.json",
                                                  overrides=overrides)
    post = PolicyProcessorPipeline.from_pretrained(
        path, config_filename="policy_postprocessor.json",
        to_transition=policy_action_to_transition, to_output=transition_to_policy_action)
    return LoadedSimVLA(policy=policy, preprocessor=pre, postprocessor=post)


def frozen_sim_vla(path: str | Path, device: str = "cpu", layers: tuple[int, ...] | None = None):
    """The generic LeRobot adapter around a trained sim VLA (see module docstring)."""
    from causeway_core.policies.base import LeRobotUnnormalizer
    from causeway_core.policies.lerobot_generic import LeRobotChunkPolicy

    loaded = load_sim_vla(path, device)
    policy = loaded.policy
    return LeRobotChunkPolicy(
        policy,
        write_site=policy.write_site(layers),
        hidden_dim=policy.hidden_dim,
        num_decoding_steps=policy.num_decoding_steps,
        unnormalizer=LeRobotUnnormalizer.from_postprocessor(loaded.postprocessor),
        chunk_length=policy.config.chunk_size,
        preprocess=lambda obs, instruction: sim_vla_batch(policy, loaded.preprocessor, obs, instruction),
        encode=policy.context,  # the context encoder once per step; decodes run the action stream only
        decode_context=policy.model.decode,
        velocity=policy.model.head_output if policy.config.head_type == "flow" else None,
    )
