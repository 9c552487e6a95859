"""Configuration of the project's small sim VLA policies (paper Sec. V-A "Policies", reproduced small).

The paper evaluates three decoder families: parallel decoding (OpenVLA-OFT, K = 1), flow matching
(π0.5, K = 10 Euler steps) and diffusion (GR00T N1.5, DiT blocks, K DDIM steps). Their weights are
not available here, so this config describes one shared small backbone (image encoder over both
cameras, frozen all-MiniLM-L6-v2 instruction encoder, proprioception) and the three heads over N = H
action tokens with their own hidden stream.

This is a registered LeRobot ``PreTrainedConfig`` (type ``causeway_sim_vla``), so ``save_pretrained``
/ ``from_pretrained`` and LeRobot's processors work on it like on π0.5 or ACT. No mechanics here.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import NormalizationMode, PreTrainedConfig
from lerobot.optim import AdamWConfig

HEAD_TYPES = ("parallel", "flow", "diffusion")


@PreTrainedConfig.register_subclass("causeway_sim_vla")
@dataclass
class SimVLAConfig(PreTrainedConfig):
    """Small VLA: shared vision-language-proprioception context + one action decoder.

    Shapes: images (3, h, w) in [0, 1] per camera, resized to ``image_size`` inside the model;
    ``observation.state`` (S,); action chunk (H = ``chunk_size``, A = 7) in the world-frame EE-delta
    action space of DESIGN.md §6 (m, rad per 0.1 s step; gripper closure in [0, 1]).

    head_type: "parallel" (learned action queries, one pass), "flow" (π0-style action expert, velocity
        field integrated with ``num_flow_steps`` Euler steps), "diffusion" (DiT blocks with adaLN-zero
        time conditioning, DDPM training, ``num_ddim_steps`` DDIM steps at inference).
    write_layer: index of the decoder block whose output (the N action tokens' hidden states, width
        ``dim_action``) is the write site of Eq. 6.
    """

    n_obs_steps: int = 1
    chunk_size: int = 16  # H
    n_action_steps: int = 8  # executed per inference (10 Hz)

    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,  # images already in [0, 1]; the CNN normalises per channel
            "STATE": NormalizationMode.MEAN_STD,
            "ACTION": NormalizationMode.MEAN_STD,
        }
    )

    head_type: str = "parallel"

    # backbone
    image_size: int = 96  # px, square resize of every camera inside the model
    dim_model: int = 128  # context width D_c
    n_heads: int = 4
    n_context_layers: int = 2
    text_embedding_dim: int = 384  # all-MiniLM-L6-v2 sentence embedding
    dropout: float = 0.0

    # action stream (decoder)
    dim_action: int = 128  # D of the write site
    n_decoder_layers: int = 4
    write_layer: int = 2

    # iterative heads
    num_flow_steps: int = 10  # K for "flow" (Euler steps on t: 1 -> 0)
    num_train_timesteps: int = 100  # DDPM steps for "diffusion" training
    num_ddim_steps: int = 10  # K for "diffusion"
    # DDIM's η for "diffusion": 0 deterministic, 1 ancestral (fresh noise at every step, DDPM's
    # posterior variance). 1 pressed, placed and stowed more often from scratch than 0 with the
    # committed head (docs/results/log/2026-12-history.md, 2026-12-18).
    ddim_eta: float = 1.0

    # training presets
    optimizer_lr: float = 3e-4
    optimizer_weight_decay: float = 1e-4
    gripper_loss_weight: float = 1.0

    def __post_init__(self):
        super().__post_init__()
        if self.head_type not in HEAD_TYPES:
            raise ValueError(f"head_type must be one of {HEAD_TYPES}, got {self.head_type!r}")
        if not 1 <= self.n_action_steps <= self.chunk_size:
            raise ValueError(
                f"n_action_steps must be in [1, chunk_size={self.chunk_size}], got {self.n_action_steps}"
            )
        if not 0 <= self.write_layer < self.n_decoder_layers:
            raise ValueError(
                f"write_layer must index a decoder block in [0, {self.n_decoder_layers}), got {self.write_layer}"
            )
        if self.n_obs_steps != 1:
            raise ValueError(f"only n_obs_steps = 1 is supported, got {self.n_obs_steps}")
        for name in ("dim_model", "dim_action"):
            if getattr(self, name) % self.n_heads:
                raise ValueError(f"{name}={getattr(self, name)} must be divisible by n_heads={self.n_heads}")
        if self.num_ddim_steps > self.num_train_timesteps:
            raise ValueError("num_ddim_steps cannot exceed num_train_timesteps")
        if not 0.0 <= self.ddim_eta <= 1.0:
            raise ValueError(f"ddim_eta must be in [0, 1], got {self.ddim_eta}")

    @property
    def num_decoding_steps(self) -> int:
        """K of Eq. 7: how often the action stream runs per decoded chunk."""
        return {"parallel": 1, "flow": self.num_flow_steps, "diffusion": self.num_ddim_steps}[self.head_type]

    def get_optimizer_preset(self) -> AdamWConfig:
        return AdamWConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        if not self.image_features:
            raise ValueError("SimVLAConfig needs at least one 'observation.images.*' input feature")
        if self.robot_state_feature is None:
            raise ValueError("SimVLAConfig needs an 'observation.state' input feature (proprioception)")
        if self.action_feature is None or tuple(self.action_feature.shape) != (7,):
            shape = None if self.action_feature is None else tuple(self.action_feature.shape)
            raise ValueError(f"SimVLAConfig needs a 7-D 'action' output feature, got {shape}")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> list[int]:
        return list(range(self.chunk_size))

    @property
    def reward_delta_indices(self) -> None:
        return None
