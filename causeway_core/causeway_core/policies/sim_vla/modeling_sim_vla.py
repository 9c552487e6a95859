"""The project's small sim VLA policies: one backbone, three action decoders (paper Sec. V-A).

Backbone (shared by all heads, trained from scratch except the frozen text encoder):
  * image encoder: one small CNN applied to every camera (front, wrist), each image resized to
    ``image_size``² and cut into a (s×s) grid of D_c-wide tokens, plus learned grid-position and
    camera embeddings;
  * instruction: frozen all-MiniLM-L6-v2 sentence embedding (384-D, see instruction_encoder.py)
    projected to one token;
  * proprioception: ``observation.state`` (normalised) projected to one token;
  * a small transformer encoder over [text, state, image tokens] → context C ∈ ℝ^{T×D_c}.

Action stream ("their own hidden stream", width D = ``dim_action``, N = H action tokens): a stack
of ``n_decoder_layers`` blocks (self-attention over the N tokens, cross-attention to C, MLP). The
heads differ in what enters the stream and how often it runs (K of Eq. 7):
  * parallel  — learned action queries, one pass (K = 1), L1 regression (OpenVLA-OFT/ACT style);
  * flow      — π0-style action expert: tokens embed the noisy chunk x_t and the flow time t,
                trained on the velocity u = ε − a of x_t = t ε + (1 − t) a, t ~ Beta(1.5, 1),
                decoded by K = ``num_flow_steps`` Euler steps from t = 1 (noise) to t = 0;
  * diffusion — DiT blocks with adaLN-zero time conditioning (GR00T N1.5 style), ε-prediction
                DDPM (squared-cosine schedule, ``num_train_timesteps``), decoded by K =
                ``num_ddim_steps`` DDIM steps (stochastic by ``ddim_eta``; noise from torch's RNG);
                with min-max-normalised actions each step's x0 estimate is clipped to [-1, 1].

Write site (Eq. 6): the output of decoder block ``write_layer`` — a (B, N, D) tensor whose N
tokens are all action tokens — runs once per decoding step, so a forward hook that adds 1_N δᵀ
realises h̃_L^(k) = h_L^(k) + 1_N δᵀ for k = 1..K. ``SimVLAPolicy.write_site()`` declares it for the
generic LeRobot adapter (causeway_core.policies.lerobot_generic.LeRobotChunkPolicy).

Actions are in LeRobot-normalised space inside the model; the postprocessor (processor_sim_vla)
unnormalises to DESIGN.md §6 units (m, rad per step; gripper closure).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from lerobot.configs import NormalizationMode
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE

from causeway_core.policies.sim_vla.configuration_sim_vla import SimVLAConfig
from causeway_core.policies.sim_vla.instruction_encoder import (
    EMBEDDING_DIM,
    SHARED_INSTRUCTION_ENCODER,
    InstructionEncoder,
)
from causeway_core.write.site import WriteSite

IMAGE_GRID_STRIDE = 16  # the CNN downsamples by 16: image_size 96 -> 6×6 tokens per camera


# ----------------------------------------------------------------------------- building blocks
class ImageEncoder(nn.Module):
    """Small CNN: (B, 3, s, s) in [0, 1] → (B, (s/16)², D) tokens with grid-position embeddings."""

    def __init__(self, image_size: int, dim: int):
        super().__init__()
        if image_size % IMAGE_GRID_STRIDE:
            raise ValueError(f"image_size must be a multiple of {IMAGE_GRID_STRIDE}, got {image_size}")
        self.image_size = image_size

        def stage(cin: int, cout: int, k: int) -> nn.Sequential:
            return nn.Sequential(nn.Conv2d(cin, cout, k, stride=2, padding=k // 2), nn.GroupNorm(8, cout), nn.GELU())

        self.net = nn.Sequential(stage(3, 32, 5), stage(32, 64, 3), stage(64, 128, 3), stage(128, dim, 3))
        grid = image_size // IMAGE_GRID_STRIDE
        self.pos = nn.Parameter(torch.randn(grid * grid, dim) * 0.02)

    def forward(self, images: Tensor) -> Tensor:
        if images.dim() != 4 or images.shape[1] != 3:
            raise ValueError(f"image batch must be (B, 3, H, W), got {tuple(images.shape)}")
        if images.shape[-2:] != (self.image_size, self.image_size):
            images = F.interpolate(images, size=(self.image_size, self.image_size), mode="bilinear",
                                   align_corners=False, antialias=True)
        x = self.net((images - 0.5) / 0.25)  # (B, D, g, g)
        return x.flatten(2).transpose(1, 2) + self.pos


def sinusoidal_embedding(t: Tensor, dim: int, max_period: float = 10_000.0) -> Tensor:
    """(B,) scalar times → (B, dim) sinusoidal features (t in [0, 1] scaled by 1000)."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    args = (t.float() * 1000.0)[:, None] * freqs[None]
    return torch.cat([torch.cos(args), torch.sin(args)], dim=-1)


class ActionBlock(nn.Module):
    """One action-stream block over N tokens: self-attn → cross-attn to context → MLP (pre-norm).

    With ``adaptive=True`` (DiT, adaLN-zero) a conditioning vector c (B, D) produces per-block shift,
    scale and gate for the self-attention and MLP sub-layers; the gates start at zero.
    Output: (B, N, D) — the tensor the write site adds δ to.
    """

    def __init__(self, dim: int, context_dim: int, n_heads: int, dropout: float, adaptive: bool):
        super().__init__()
        self.adaptive = adaptive
        self.norm1 = nn.LayerNorm(dim, elementwise_affine=not adaptive)
        self.self_attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True)
        self.norm2 = nn.LayerNorm(dim)
        self.cross_attn = nn.MultiheadAttention(dim, n_heads, dropout=dropout, batch_first=True,
                                                kdim=context_dim, vdim=context_dim)
        self.norm3 = nn.LayerNorm(dim, elementwise_affine=not adaptive)
        self.mlp = nn.Sequential(nn.Linear(dim, 4 * dim), nn.GELU(), nn.Linear(4 * dim, dim))
        if adaptive:
            self.modulation = nn.Sequential(nn.SiLU(), nn.Linear(dim, 6 * dim))
            nn.init.zeros_(self.modulation[1].weight)
            nn.init.zeros_(self.modulation[1].bias)

    def forward(self, h: Tensor, context: Tensor, cond: Tensor | None = None) -> Tensor:
        if self.adaptive:
            if cond is None:
                raise ValueError("adaptive (DiT) block needs a conditioning vector")
            s1, b1, g1, s2, b2, g2 = self.modulation(cond)[:, None].chunk(6, dim=-1)
            x = self.norm1(h) * (1 + s1) + b1
            h = h + g1 * self.self_attn(x, x, x, need_weights=False)[0]
        else:
            x = self.norm1(h)
            h = h + self.self_attn(x, x, x, need_weights=False)[0]
        x = self.norm2(h)
        h = h + self.cross_attn(x, context, context, need_weights=False)[0]
        if self.adaptive:
            h = h + g2 * self.mlp(self.norm3(h) * (1 + s2) + b2)
        else:
            h = h + self.mlp(self.norm3(h))
        return h


class ActionDecoder(nn.Module):
    """The action stream: ``blocks`` (write site lives here) + output projection to A = 7."""

    def __init__(self, config: SimVLAConfig, action_dim: int):
        super().__init__()
        d = config.dim_action
        adaptive = config.head_type == "diffusion"
        self.blocks = nn.ModuleList(
            ActionBlock(d, config.dim_model, config.n_heads, config.dropout, adaptive)
            for _ in range(config.n_decoder_layers)
        )
        self.final_norm = nn.LayerNorm(d)
        self.out = nn.Linear(d, action_dim)

    def forward(self, tokens: Tensor, context: Tensor, cond: Tensor | None = None) -> Tensor:
        h = tokens
        for block in self.blocks:
            h = block(h, context, cond)
        return self.out(self.final_norm(h))


# ----------------------------------------------------------------------------- the network
class SimVLAModel(nn.Module):
    """Backbone + head. ``decode(context)`` returns the normalised chunk (B, H, A)."""

    def __init__(self, config: SimVLAConfig):
        super().__init__()
        self.config = config
        d, da = config.dim_model, config.dim_action
        self.camera_keys = sorted(config.image_features)
        state_dim = int(config.robot_state_feature.shape[0])
        self.action_dim = int(config.action_feature.shape[0])
        h = config.chunk_size

        self.image_encoder = ImageEncoder(config.image_size, d)
        self.camera_embedding = nn.Parameter(torch.randn(len(self.camera_keys), d) * 0.02)
        self.text_proj = nn.Sequential(nn.Linear(EMBEDDING_DIM, d), nn.GELU(), nn.Linear(d, d))
        self.state_proj = nn.Sequential(nn.Linear(state_dim, d), nn.GELU(), nn.Linear(d, d))
        self.type_embedding = nn.Parameter(torch.randn(2, d) * 0.02)  # text, state
        layer = nn.TransformerEncoderLayer(d, config.n_heads, 4 * d, config.dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.context_encoder = nn.TransformerEncoder(layer, config.n_context_layers, enable_nested_tensor=False)
        self.context_norm = nn.LayerNorm(d)

        self.action_pos = nn.Parameter(torch.randn(h, da) * 0.02)
        if config.head_type == "parallel":
            self.action_queries = nn.Parameter(torch.randn(h, da) * 0.02)
        else:
            self.action_in = nn.Linear(self.action_dim, da)
            self.time_mlp = nn.Sequential(nn.Linear(da, da), nn.SiLU(), nn.Linear(da, da))
            if config.head_type == "flow":  # π0: fuse action and time embeddings per token
                self.action_time_mlp = nn.Sequential(nn.Linear(2 * da, da), nn.SiLU(), nn.Linear(da, da))
        self.decoder = ActionDecoder(config, self.action_dim)
        if config.head_type == "diffusion":
            betas = _squared_cosine_betas(config.num_train_timesteps)
            self.register_buffer("alphas_cumprod", torch.cumprod(1.0 - betas, dim=0), persistent=False)

    # -- context ------------------------------------------------------------------------------
    def encode_context(self, batch: dict, text_embedding: Tensor) -> Tensor:
        """(B, 2 + n_cam·g², D_c) context tokens from images, instruction embedding, state."""
        state = batch[OBS_STATE]
        tokens = [
            (self.text_proj(text_embedding) + self.type_embedding[0])[:, None],
            (self.state_proj(state) + self.type_embedding[1])[:, None],
        ]
        for i, key in enumerate(self.camera_keys):
            tokens.append(self.image_encoder(batch[key]) + self.camera_embedding[i])
        x = torch.cat(tokens, dim=1)
        return self.context_norm(self.context_encoder(x))

    # -- heads --------------------------------------------------------------------------------
    def _noisy_tokens(self, x: Tensor, t: Tensor) -> tuple[Tensor, Tensor]:
        """Action-stream input for iterative heads: tokens (B, H, D) and the time vector (B, D)."""
        t_emb = self.time_mlp(sinusoidal_embedding(t, self.config.dim_action))
        a_emb = self.action_in(x)
        if self.config.head_type == "flow":
            fused = torch.cat([a_emb, t_emb[:, None].expand_as(a_emb)], dim=-1)
            return self.action_time_mlp(fused) + self.action_pos, t_emb
        return a_emb + self.action_pos, t_emb

    def head_output(self, context: Tensor, x: Tensor | None = None, t: Tensor | None = None) -> Tensor:
        """One pass of the action stream. parallel: chunk; flow: velocity; diffusion: ε."""
        b = context.shape[0]
        if self.config.head_type == "parallel":
            tokens = (self.action_queries + self.action_pos).expand(b, -1, -1)
            return self.decoder(tokens, context)
        tokens, t_emb = self._noisy_tokens(x, t)
        cond = t_emb if self.config.head_type == "diffusion" else None
        return self.decoder(tokens, context, cond)

    def decode(self, context: Tensor) -> Tensor:
        """Normalised chunk (B, H, A) by the head's K decoding steps (noise from the global RNG)."""
        cfg = self.config
        b, h, a = context.shape[0], cfg.chunk_size, self.action_dim
        if cfg.head_type == "parallel":
            return self.head_output(context)
        x = torch.randn(b, h, a, device=context.device, dtype=context.dtype)
        if cfg.head_type == "flow":
            k = cfg.num_flow_steps
            dt = -1.0 / k
            for i in range(k):
                t = torch.full((b,), 1.0 + i * dt, device=context.device)
                x = x + dt * self.head_output(context, x, t)
            return x
        # diffusion: DDIM (Song et al. 2021, Eq. 12) with σ_t = η √((1−ᾱ_prev)/(1−ᾱ_t)) √(1−ᾱ_t/ᾱ_prev);
        # η = 0 deterministic, η = 1 the DDPM posterior's variance on the K-step subsequence
        n_train = cfg.num_train_timesteps
        steps = self.ddim_timesteps()
        ac = self.alphas_cumprod
        clip_x0 = cfg.normalization_mapping["ACTION"] == NormalizationMode.MIN_MAX
        for i, step in enumerate(steps):
            a_t = ac[step]
            a_prev = ac[steps[i + 1]] if i + 1 < len(steps) else torch.ones((), device=ac.device)
            t = torch.full((b,), step / n_train, device=context.device)
            eps = self.head_output(context, x, t)
            x0 = (x - (1 - a_t).sqrt() * eps) / a_t.sqrt()
            if clip_x0:  # min-max-normalised actions live in [-1, 1] (Diffusion Policy's clip_sample)
                x0 = x0.clamp(-1.0, 1.0)
            sigma = cfg.ddim_eta * ((1 - a_prev) / (1 - a_t) * (1 - a_t / a_prev)).sqrt()
            x = a_prev.sqrt() * x0 + (1 - a_prev - sigma**2).clamp(min=0).sqrt() * eps  # ≥ 0 up to rounding
            if cfg.ddim_eta > 0:
                x = x + sigma * torch.randn_like(x)
        return x

    def ddim_timesteps(self) -> list[int]:
        """The K training timesteps DDIM visits, "leading" spacing as diffusers' DDIM default:
        (K-1)·s, ..., s, 0 with s = n_train // K. Starting at the last training step instead
        (ᾱ ≈ 2e-7 under the capped cosine schedule) divides the first x0 estimate by √ᾱ ≈ 5e-4,
        which turned every ε error into a chunk ~100 std off."""
        k, stride = self.config.num_ddim_steps, self.config.num_train_timesteps // self.config.num_ddim_steps
        return list(range((k - 1) * stride, -1, -stride))

    def loss(self, context: Tensor, actions: Tensor, valid: Tensor, gripper_weight: float) -> Tensor:
        """Training loss on normalised chunks ``actions`` (B, H, A); ``valid`` (B, H) masks padding."""
        cfg = self.config
        b = actions.shape[0]
        w = torch.ones(self.action_dim, device=actions.device)
        w[-1] = gripper_weight
        if cfg.head_type == "parallel":
            err = (self.head_output(context) - actions).abs()
        elif cfg.head_type == "flow":
            t = torch.distributions.Beta(1.5, 1.0).sample((b,)).to(actions.device) * 0.999 + 0.001
            eps = torch.randn_like(actions)
            x_t = t[:, None, None] * eps + (1 - t[:, None, None]) * actions
            err = (self.head_output(context, x_t, t) - (eps - actions)) ** 2
        else:
            n_train = cfg.num_train_timesteps
            step = torch.randint(0, n_train, (b,), device=actions.device)
            a_t = self.alphas_cumprod[step][:, None, None]
            eps = torch.randn_like(actions)
            x_t = a_t.sqrt() * actions + (1 - a_t).sqrt() * eps
            err = (self.head_output(context, x_t, step.float() / n_train) - eps) ** 2
        err = (err * w).mean(-1)
        mask = valid.float()
        return (err * mask).sum() / mask.sum().clamp(min=1.0)


def _squared_cosine_betas(n: int, max_beta: float = 0.999) -> Tensor:
    """Improved-DDPM squared-cosine schedule (Nichol & Dhariwal 2021), as diffusers' squaredcos_cap_v2."""
    def alpha_bar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    return torch.tensor([min(1 - alpha_bar((i + 1) / n) / alpha_bar(i / n), max_beta) for i in range(n)])


# ----------------------------------------------------------------------------- LeRobot policy
class SimVLAPolicy(PreTrainedPolicy):
    """LeRobot ``PreTrainedPolicy`` wrapping :class:`SimVLAModel` (type ``causeway_sim_vla``).

    Batches are the *preprocessed* ones (processor_sim_vla: state/action normalised, images [0,1]);
    the instruction string(s) come in ``batch["task"]`` (str or list of B strings), as LeRobot's
    datasets and the generic adapter provide them. ``predict_action_chunk`` returns the normalised
    chunk (B, H, 7); the postprocessor unnormalises it.
    """

    config_class = SimVLAConfig
    name = "causeway_sim_vla"

    def __init__(self, config: SimVLAConfig, instruction_encoder: InstructionEncoder | None = None, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.config = config
        self.model = SimVLAModel(config)
        self.instruction_encoder = instruction_encoder or SHARED_INSTRUCTION_ENCODER
        self.reset()

    # -- write site (Eq. 6) -------------------------------------------------------------------
    def write_site(self, layers: tuple[int, ...] | None = None) -> WriteSite:
        """Decoder block outputs (B, N, D_a): every token is one of the N = H action tokens."""
        n = self.config.n_decoder_layers
        chosen = tuple(layers) if layers is not None else (self.config.write_layer,)
        for i in chosen:
            if not 0 <= i < n:
                raise ValueError(f"write layer {i} outside the decoder's {n} blocks")
        return WriteSite(layer_paths=tuple(f"model.decoder.blocks.{i}" for i in chosen), token_axis=1,
                         num_action_tokens=self.config.chunk_size)

    @property
    def hidden_dim(self) -> int:
        return self.config.dim_action

    @property
    def num_decoding_steps(self) -> int:
        return self.config.num_decoding_steps

    # -- LeRobot API --------------------------------------------------------------------------
    def get_optim_params(self) -> dict:
        return self.parameters()

    def reset(self) -> None:
        self._queue: list[Tensor] = []

    def _text_embedding(self, batch: dict) -> Tensor:
        if "task" not in batch:
            raise ValueError("batch has no 'task' (the instruction string); the policy is language-conditioned")
        tasks = batch["task"]
        b = batch[OBS_STATE].shape[0]
        if isinstance(tasks, str):
            tasks = [tasks] * b
        tasks = list(tasks)
        if len(tasks) != b:
            raise ValueError(f"batch has {len(tasks)} instructions for {b} observations")
        return self.instruction_encoder.encode(tasks).to(batch[OBS_STATE].device)

    def _check_inputs(self, batch: dict) -> None:
        for key, ft in self.config.input_features.items():
            if key not in batch:
                raise ValueError(f"batch is missing {key!r} (policy inputs: {sorted(self.config.input_features)})")
            if batch[key].dim() != len(ft.shape) + 1:
                raise ValueError(f"{key!r} has shape {tuple(batch[key].shape)}; expected (B, {', '.join(map(str, ft.shape))})")

    def context(self, batch: dict) -> Tensor:
        self._check_inputs(batch)
        return self.model.encode_context(batch, self._text_embedding(batch))

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict, **kwargs) -> Tensor:
        """Normalised chunk (B, H, 7). Iterative heads draw their initial noise from torch's RNG."""
        self.eval()
        return self.model.decode(self.context(batch))

    @torch.no_grad()
    def select_action(self, batch: dict, **kwargs) -> Tensor:
        """Next normalised action (B, 7); a new chunk is decoded every ``n_action_steps`` steps."""
        if not self._queue:
            chunk = self.predict_action_chunk(batch)[:, : self.config.n_action_steps]
            self._queue = list(chunk.transpose(0, 1))
        return self._queue.pop(0)

    def forward(self, batch: dict) -> tuple[Tensor, dict]:
        """Training loss on a preprocessed batch with ``action`` (B, H, 7) and ``action_is_pad``."""
        actions = batch[ACTION]
        if actions.dim() != 3 or actions.shape[1:] != (self.config.chunk_size, self.model.action_dim):
            raise ValueError(f"action batch must be (B, {self.config.chunk_size}, {self.model.action_dim}), got {tuple(actions.shape)}")
        pad = batch.get("action_is_pad")
        valid = ~pad if pad is not None else torch.ones(actions.shape[:2], dtype=torch.bool, device=actions.device)
        loss = self.model.loss(self.context(batch), actions, valid, self.config.gripper_loss_weight)
        return loss, {"loss": float(loss.detach())}
