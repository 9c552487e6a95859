"""Typed configuration of the evaluation harness (``hardware_config/config/eval.yaml``).

Paper Sec. V-A "Protocol and metric": ℓ_A runs from an initial state, ℓ_B is issued at step 30,
step 60 or after A completes (policy steps, 10 Hz), over 8 initial states × R rollouts, for every
ordered task pair; from-scratch trials run ℓ_B from the same initial states (ρ_B, Sec. III-A). No
mechanics here: :mod:`causeway_core.eval.rollout` runs trials.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from causeway_core.config import ConfigError, from_mapping

TIMINGS = ("30", "60", "done")
STEERING_METHODS = ("bare", "cpg", "caa", "action", "causeway")
REFERENCE_METHODS = ("placement", "servo_single", "servo_wrist_first")
METHODS = STEERING_METHODS + REFERENCE_METHODS


@dataclass(frozen=True)
class ProtocolConfig:
    """timings: subset of ("30", "60", "done"); source_horizon: steps A gets to complete before a
    "done" switch; target_horizon: steps B gets after the switch, and from scratch (ρ_B, so the
    islands table compares like for like); n_action_steps: actions executed per chunk (None: the
    bundle's, config.json ``n_action_steps``)."""

    timings: tuple[str, ...] = TIMINGS
    n_initial_states: int = 8
    rollouts: int = 3
    source_horizon: int = 200
    target_horizon: int = 250
    n_action_steps: int | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "timings", tuple(str(t) for t in self.timings))
        bad = [t for t in self.timings if t not in TIMINGS]
        if bad or not self.timings:
            raise ConfigError(f"timings must be a non-empty subset of {TIMINGS}, got {list(self.timings)}")
        for name in ("n_initial_states", "rollouts", "source_horizon", "target_horizon", "n_action_steps"):
            if name == "n_action_steps" and self.n_action_steps is None:
                continue
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.source_horizon <= 60 and "60" in self.timings:
            raise ConfigError("source_horizon must exceed 60 steps when timing '60' is evaluated")


@dataclass(frozen=True)
class ActionResidualConfig:
    """Per-action residual magnitudes of the action-space baseline (m, rad, closure per step)."""

    position: float = 0.005
    approach: float = 0.02
    roll: float = 0.02
    gripper: float = 0.1


@dataclass(frozen=True)
class BaselineConfig:
    cpg_weight: float = 2.0
    caa_gain: float = 1.0
    action_residual: ActionResidualConfig = ActionResidualConfig()


@dataclass(frozen=True)
class ReferenceConfig:
    """Privileged servo references: Cartesian servo speeds, step budget, 'reached' tolerances."""

    servo_speed_m: float = 0.011
    servo_rate_rad: float = 0.10
    servo_max_steps: int = 120
    servo_reached_m: float = 0.005
    servo_reached_rad: float = 0.05
    wrist_first_lift_m: float = 0.05

    def __post_init__(self) -> None:
        for name in ("servo_speed_m", "servo_rate_rad", "servo_reached_m", "servo_reached_rad"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0")
        if self.servo_max_steps < 1:
            raise ConfigError("servo_max_steps must be >= 1")


@dataclass(frozen=True)
class RenderConfig:
    """size None: camera sizes of cameras.yaml (what the policy was trained on); an int: square
    images of that size (CI and development with untrained policies only).

    image_age_steps: how many control steps the images the policy plans from are older than its
    joint state (0: rendered at the plan step). Under ROS they are 0-1 steps old (sim_node's
    cameras publish at 10 Hz on sim time), on the real arm by the camera's latency."""

    size: int | None = None
    image_age_steps: int = 0

    def __post_init__(self) -> None:
        if self.size is not None and (not isinstance(self.size, int) or self.size < 8):
            raise ConfigError(f"render.size must be null or an int >= 8, got {self.size!r}")
        if not isinstance(self.image_age_steps, int) or isinstance(self.image_age_steps, bool) \
                or self.image_age_steps < 0:
            raise ConfigError(f"render.image_age_steps must be an int >= 0, got {self.image_age_steps!r}")


@dataclass(frozen=True)
class ToleranceSweepConfig:
    """Offsets around the open-phase T* (Fig. 2): position along the approach-normal x axis of R*
    (m), approach-axis tilt (deg, about R*'s x axis), roll about the approach axis (rad)."""

    position_m: tuple[float, ...] = (-0.04, -0.02, -0.01, 0.0, 0.01, 0.02, 0.04)
    approach_deg: tuple[float, ...] = (-20.0, -10.0, -5.0, -2.0, -1.0, 0.0, 1.0, 2.0, 5.0, 10.0, 20.0)
    roll_rad: tuple[float, ...] = (-0.3, -0.15, -0.05, 0.0, 0.05, 0.15, 0.3, 0.5)
    horizon: int = 200

    def __post_init__(self) -> None:
        for name in ("position_m", "approach_deg", "roll_rad"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))


@dataclass(frozen=True)
class DiagnosticsConfig:
    escape_steps: tuple[int, ...] = (0, 15, 30, 45, 60)
    escape_horizon: int = 60
    escape_reach_m: float = 0.05
    escape_threshold: float = 0.5
    gate_steps: tuple[int, ...] = (0, 10, 20, 30, 40, 50, 60)
    tolerance: ToleranceSweepConfig = ToleranceSweepConfig()

    def __post_init__(self) -> None:
        object.__setattr__(self, "escape_steps", tuple(int(v) for v in self.escape_steps))
        object.__setattr__(self, "gate_steps", tuple(int(v) for v in self.gate_steps))
        if any(v < 0 for v in self.escape_steps + self.gate_steps):
            raise ConfigError("diagnostic steps must be >= 0")


@dataclass(frozen=True)
class EvalConfig:
    protocol: ProtocolConfig = ProtocolConfig()
    methods: tuple[str, ...] = METHODS
    baselines: BaselineConfig = BaselineConfig()
    references: ReferenceConfig = ReferenceConfig()
    render: RenderConfig = RenderConfig()
    diagnostics: DiagnosticsConfig = DiagnosticsConfig()

    def __post_init__(self) -> None:
        object.__setattr__(self, "methods", tuple(self.methods))
        bad = [m for m in self.methods if m not in METHODS]
        if bad:
            raise ConfigError(f"unknown method(s) {bad}; known: {list(METHODS)}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


_TUPLE_FIELDS = {"timings", "methods", "escape_steps", "gate_steps", "position_m", "approach_deg", "roll_rad"}


def _tuples(data: Any) -> Any:
    """YAML lists → tuples for the tuple-typed fields (from_mapping checks scalars only)."""
    if isinstance(data, dict):
        return {k: (tuple(v) if k in _TUPLE_FIELDS and isinstance(v, list) else _tuples(v)) for k, v in data.items()}
    return data


def eval_config_from_mapping(data: Any, where: str = "eval.yaml:") -> EvalConfig:
    if not isinstance(data, dict):
        raise ConfigError(f"{where} top level must be a mapping")
    data = _tuples(data)
    render = data.get("render")
    if isinstance(render, dict) and render.get("size") is not None and not isinstance(render["size"], int):
        raise ConfigError(f"{where} render.size must be null or an integer")
    return from_mapping(EvalConfig, data, where)


def load_eval_config(path: str | Path | None = None) -> EvalConfig:
    """Load ``eval.yaml`` (default: hardware_config/config/eval.yaml)."""
    import yaml

    if path is None:
        from causeway_core.paths import config_file

        path = config_file("eval.yaml")
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path.name}: not valid YAML: {exc}") from None
    return eval_config_from_mapping(data, f"{path.name}:")


def with_overrides(config: EvalConfig, **protocol_overrides: Any) -> EvalConfig:
    """A copy with some protocol fields replaced (CLI flags: --rollouts, --initial-states, ...)."""
    kept = {k: v for k, v in protocol_overrides.items() if v is not None}
    return dataclasses.replace(config, protocol=dataclasses.replace(config.protocol, **kept)) if kept else config


__all__ = [
    "ActionResidualConfig", "BaselineConfig", "DiagnosticsConfig", "EvalConfig", "METHODS",
    "ProtocolConfig", "REFERENCE_METHODS", "ReferenceConfig", "RenderConfig", "STEERING_METHODS",
    "TIMINGS", "ToleranceSweepConfig", "eval_config_from_mapping", "load_eval_config", "with_overrides",
]
