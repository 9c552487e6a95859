"""Typed configuration of the method: gain profiles, schedule thresholds, basin tolerances.

The values live in ``hardware_config/config/``:

* ``gains.yaml``    — per-architecture :class:`GainProfile` (α_p, α_⊥, α_r^max, α_g of Eq. 15-16;
  paper Sec. V-A: one fixed profile per architecture, shared across pairs and switch timings);
* ``schedule.yaml`` — :class:`ScheduleConfig` (Sec. IV-B: γ, N_γ, N_d, d0 of Eq. 17, ḡ, the
  Eq. 15 taper κ/ε, the handoff neighbourhood) and the :class:`TargetRuleConfig` of the T* rule;
* ``basin.yaml``    — :class:`BasinConfig`: component tolerances of S_B(g) (Sec. III-B), the
  gripper-state thresholds and the demonstrated-set segmentation.

Every dataclass validates itself; the YAML loaders additionally reject unknown and missing keys
and wrong types. Every error is a :class:`ConfigError` whose message names the offending key as
``file: section.key``. Only numpy-free stdlib + PyYAML is used.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = [
    "BasinConfig",
    "BasinTolerances",
    "ConfigError",
    "DemonstratedSetConfig",
    "GainProfile",
    "GripperThresholds",
    "Neighbourhood",
    "ScheduleConfig",
    "TargetRuleConfig",
    "from_mapping",
    "load_basin_config",
    "load_gain_profile",
    "load_gain_profiles",
    "load_schedule_config",
]


class ConfigError(ValueError):
    """A configuration value or file is invalid; the message names the key."""


# --------------------------------------------------------------------------------------------
# Field checks (used by the dataclasses' __post_init__)
# --------------------------------------------------------------------------------------------


def _number(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    if not math.isfinite(float(value)):
        raise ConfigError(f"{name} must be finite, got {value!r}")
    return float(value)


def _nonneg(name: str, value: Any) -> None:
    if _number(name, value) < 0.0:
        raise ConfigError(f"{name} must be >= 0, got {value!r}")


def _positive(name: str, value: Any) -> None:
    if _number(name, value) <= 0.0:
        raise ConfigError(f"{name} must be > 0, got {value!r}")


def _fraction(name: str, value: Any, *, open_low: bool = False) -> None:
    v = _number(name, value)
    if v > 1.0 or v < 0.0 or (open_low and v == 0.0):
        bound = "(0, 1]" if open_low else "[0, 1]"
        raise ConfigError(f"{name} must lie in {bound}, got {value!r}")


def _count(name: str, value: Any, minimum: int = 0) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an integer, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise ConfigError(f"{name} must be >= {minimum}, got {value!r}")


def _angle_deg(name: str, value: Any, upper: float = 180.0) -> None:
    v = _number(name, value)
    if not 0.0 < v <= upper:
        raise ConfigError(f"{name} must lie in (0, {upper}] degrees, got {value!r}")


# --------------------------------------------------------------------------------------------
# Dataclasses
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GainProfile:
    """Per-channel write gains of Eq. 16 for one architecture (norms in representation space).

    ``roll_max`` is α_r^max of the Eq. 15 taper; the schedule applies the taper. All ≥ 0.

    Options beyond the paper's rule (off by default; a profile that sets one is reported as its own
    row, never as the headline Causeway):

    * ``hold_open`` — during the return to a T* whose demonstrated hand is open (PREPOINT,
      APPROACH and DWELL of the open branch), the gripper channel α_g ĝ^g joins the position and
      orientation channels, so the policy's premature closures are opposed while the hand moves
      (instead of stopping the return for a re-open, RELEASE) and the hand is handed over open,
      as T* was demonstrated;
    * ``position_taper_m`` κ_p — the position gain tapers like the roll gain of Eq. 15,
      α_p · min(1, |e_p| / κ_p), so the normalised position direction does not push the hand
      through its target at full strength (0 = off);
    * ``handoff_inside`` — the hand counts as inside the handoff neighbourhood of T* only with
      T*'s demonstrated gripper state as well as its pose (ξ's discrete g: open, closed empty,
      holding o_B), and the write hands over only from inside: the dwell counts the steps spent
      inside, leaving the neighbourhood during it resumes APPROACH, and the handoff waits until
      N_d steps inside are done with the hand inside. (The paper's dwell counts steps from the
      entry; its neighbourhood is a pose test.)
    """

    name: str
    position: float
    approach: float
    roll_max: float
    gripper: float
    hold_open: bool = False
    position_taper_m: float = 0.0
    handoff_inside: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ConfigError(f"name must be a non-empty string, got {self.name!r}")
        for key in ("position", "approach", "roll_max", "gripper", "position_taper_m"):
            _nonneg(key, getattr(self, key))
        for key in ("hold_open", "handoff_inside"):
            if not isinstance(getattr(self, key), bool):
                raise ConfigError(f"{key} must be true or false, got {getattr(self, key)!r}")

    @property
    def options(self) -> tuple[str, ...]:
        """The options beyond the paper's rule this profile turns on (empty: the headline rule)."""
        return tuple(n for n, on in (("hold_open", self.hold_open), ("position_taper", self.position_taper_m > 0),
                                     ("handoff_inside", self.handoff_inside)) if on)


@dataclass(frozen=True)
class Neighbourhood:
    """Handoff neighbourhood of T* (Sec. IV-A "Target", IV-B "Handoff").

    The hand is inside when ``|p − p*| ≤ position_m`` and the angle between its approach axis
    and ẑ*_w is ≤ ``approach_axis_deg``. Roll is deliberately not part of it: the roll channel
    is switched off during the dwell so as not to constrain the policy's wrist (Sec. IV-B).
    """

    position_m: float = 0.03
    approach_axis_deg: float = 20.0

    def __post_init__(self) -> None:
        _positive("position_m", self.position_m)
        _angle_deg("approach_axis_deg", self.approach_axis_deg)

    @property
    def approach_axis_rad(self) -> float:
        return math.radians(self.approach_axis_deg)


@dataclass(frozen=True)
class TargetRuleConfig:
    """Parameters of the one fixed T* rule (:mod:`causeway_core.targets`), shared by all tasks.

    ``approach_offset_m``: open phase — T* is the demonstrated state this far (straight-line
    distance) from the contact pose, before contact (paper Sec. III-B: ~120 mm).
    ``placement_offset_m``: closed phase — T* is the demonstrated state this far from the
    grasp-completion pose, after it, within the start of the placement segment.
    ``min_demonstrations``: fewer demonstrations of a task than this support no T*.
    ``min_support``: share of the per-demonstration candidates that must agree with T* on the
    hand's orientation (basin tolerances) and gripper state (else the task is refused).
    """

    approach_offset_m: float = 0.12
    placement_offset_m: float = 0.05
    min_demonstrations: int = 3
    min_support: float = 0.6

    def __post_init__(self) -> None:
        _positive("approach_offset_m", self.approach_offset_m)
        _positive("placement_offset_m", self.placement_offset_m)
        if not isinstance(self.min_demonstrations, int) or self.min_demonstrations < 1:
            raise ConfigError(f"min_demonstrations must be an integer >= 1, got {self.min_demonstrations!r}")
        if not 0.0 < float(self.min_support) <= 1.0:
            raise ConfigError(f"min_support must be in (0, 1], got {self.min_support!r}")


@dataclass(frozen=True)
class ScheduleConfig:
    """Thresholds of the engagement/handoff schedule (paper Sec. IV-B), in policy steps (10 Hz).

    gamma_rad            γ: position target switches p0 → p* once |r| < γ ...
    n_gamma              N_γ: ... or after this many further steps at the pre-point;
    n_dwell              N_d: at most this many write steps inside the neighbourhood;
    prepoint_distance_m  d0 of Eq. 17 (p0 = p* − d0 ẑ*_w);
    release_opening      ḡ: release ends when the measured opening 1 − closure exceeds this;
    roll_kappa_rad       κ, roll_deadband_rad ε of the Eq. 15 taper;
    prepoint_reached_m,
    prepoint_axis_deg    "p0 reached and the approach axis aligned": |p − p0| and the angle
                         between ẑ_w and ẑ*_w at most these;
    early_handoff_steps  consecutive in-neighbourhood steps closed around a non-empty grasp that
                         end the write early (paper: 2);
    neighbourhood        the handoff neighbourhood of T*;
    target_rule          parameters of the T* rule.
    """

    gamma_rad: float = 0.3
    n_gamma: int = 20
    n_dwell: int = 15
    prepoint_distance_m: float = 0.05
    release_opening: float = 0.8
    roll_kappa_rad: float = 0.3
    roll_deadband_rad: float = 0.02
    prepoint_reached_m: float = 0.02
    prepoint_axis_deg: float = 10.0
    early_handoff_steps: int = 2
    neighbourhood: Neighbourhood = field(default_factory=Neighbourhood)
    target_rule: TargetRuleConfig = field(default_factory=TargetRuleConfig)

    def __post_init__(self) -> None:
        _positive("gamma_rad", self.gamma_rad)
        if self.gamma_rad > math.pi:
            raise ConfigError(f"gamma_rad must be <= pi, got {self.gamma_rad!r}")
        _count("n_gamma", self.n_gamma, 0)
        _count("n_dwell", self.n_dwell, 0)
        _nonneg("prepoint_distance_m", self.prepoint_distance_m)
        _fraction("release_opening", self.release_opening)
        _positive("roll_kappa_rad", self.roll_kappa_rad)
        _nonneg("roll_deadband_rad", self.roll_deadband_rad)
        _positive("prepoint_reached_m", self.prepoint_reached_m)
        _angle_deg("prepoint_axis_deg", self.prepoint_axis_deg)
        _count("early_handoff_steps", self.early_handoff_steps, 1)
        if not isinstance(self.neighbourhood, Neighbourhood):
            raise ConfigError("neighbourhood must be a Neighbourhood")
        if not isinstance(self.target_rule, TargetRuleConfig):
            raise ConfigError("target_rule must be a TargetRuleConfig")

    @property
    def prepoint_axis_rad(self) -> float:
        return math.radians(self.prepoint_axis_deg)


@dataclass(frozen=True)
class BasinTolerances:
    """Component tolerances of the entry basin S_B(g) (paper Sec. III-B, Fig. 2).

    position_m         |(p_EE − p_ref) − (p_EE − p_ref)_demo| ≤ this (30 mm);
    approach_axis_deg  angle between ẑ_w and the demonstrated ẑ_w ≤ this (±20°);
    roll_positive_rad,
    roll_negative_rad  the roll offset ρ of the hand relative to the demonstrated orientation
                       (:func:`causeway_core.geometry.roll_offset`) must satisfy
                       −roll_negative_rad ≤ ρ ≤ roll_positive_rad (+0.5 / −0.15 rad).
    The gripper component is discrete (open vs closed, and which object is held).
    """

    position_m: float = 0.030
    approach_axis_deg: float = 20.0
    roll_positive_rad: float = 0.5
    roll_negative_rad: float = 0.15

    def __post_init__(self) -> None:
        _positive("position_m", self.position_m)
        _angle_deg("approach_axis_deg", self.approach_axis_deg)
        _nonneg("roll_positive_rad", self.roll_positive_rad)
        _nonneg("roll_negative_rad", self.roll_negative_rad)
        if self.roll_positive_rad > math.pi or self.roll_negative_rad > math.pi:
            raise ConfigError("roll_positive_rad / roll_negative_rad must be <= pi")

    @property
    def approach_axis_rad(self) -> float:
        return math.radians(self.approach_axis_deg)


@dataclass(frozen=True)
class GripperThresholds:
    """How the discrete gripper state is read from closures (``closure = drive_joint / 0.85``).

    open_max_closure    the hand counts as open when the measured closure is ≤ this;
    command_closed_min  a command ≥ this is a "close" command;
    full_closure_min    a close command whose fingers stopped more than (1 − this) short of the
                        commanded closure has something in the hand (for a full close: fingers
                        stopped below this closure);
    stall_tolerance     when the previous closure is known, the fingers count as stopped when
                        the closure changed by at most this between consecutive steps;
    hold_radius_m       the held object is the nearest named object to the TCP within this.
    """

    open_max_closure: float = 0.25
    command_closed_min: float = 0.5
    full_closure_min: float = 0.9
    stall_tolerance: float = 0.02
    hold_radius_m: float = 0.10

    def __post_init__(self) -> None:
        _fraction("open_max_closure", self.open_max_closure)
        _fraction("command_closed_min", self.command_closed_min, open_low=True)
        _fraction("full_closure_min", self.full_closure_min, open_low=True)
        _nonneg("stall_tolerance", self.stall_tolerance)
        _positive("hold_radius_m", self.hold_radius_m)
        if self.full_closure_min <= self.open_max_closure:
            raise ConfigError(
                f"full_closure_min ({self.full_closure_min}) must exceed open_max_closure "
                f"({self.open_max_closure})"
            )


@dataclass(frozen=True)
class DemonstratedSetConfig:
    """Segmentation of demonstrations into the per-phase demonstrated sets M_B (Sec. III-B).

    placement_steps: the closed-phase set is the first this-many steps (10 Hz) from grasp
    completion on — "the beginning of the placement segment".
    """

    placement_steps: int = 15

    def __post_init__(self) -> None:
        _count("placement_steps", self.placement_steps, 1)


@dataclass(frozen=True)
class BasinConfig:
    """Everything in ``basin.yaml``."""

    tolerances: BasinTolerances = field(default_factory=BasinTolerances)
    gripper: GripperThresholds = field(default_factory=GripperThresholds)
    demonstrated_set: DemonstratedSetConfig = field(default_factory=DemonstratedSetConfig)


# --------------------------------------------------------------------------------------------
# Strict mapping -> dataclass
# --------------------------------------------------------------------------------------------


def _join(where: str, key: str) -> str:
    return f"{where} {key}" if where.endswith(":") else f"{where}.{key}"


def from_mapping(cls: type, data: Any, where: str) -> Any:
    """Build dataclass ``cls`` from a mapping, rejecting unknown / missing keys and bad types.

    ``where`` prefixes every error message (e.g. ``"schedule.yaml: schedule"``), so a message
    reads ``schedule.yaml: schedule.gamma_rad must be > 0, got 0``. Keys with dataclass defaults
    may be omitted.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where} must be a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(map(str, data)) - set(fields))
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(fields)}")
    kwargs = {}
    for name, f in fields.items():
        key = _join(where, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{key} is missing")
            continue
        value = data[name]
        typ = hints[name]
        if dataclasses.is_dataclass(typ):
            value = from_mapping(typ, value, key)
        elif typ is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ConfigError(f"{key} must be a number, got {type(value).__name__} {value!r}")
            value = float(value)
        elif typ is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{key} must be an integer, got {type(value).__name__} {value!r}")
        elif typ is str:
            if not isinstance(value, str):
                raise ConfigError(f"{key} must be a string, got {type(value).__name__} {value!r}")
        kwargs[name] = value
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        raise ConfigError(_join(where, str(exc))) from None


def _read_yaml(path: Path) -> Any:
    import yaml

    try:
        with open(path, encoding="utf-8") as fh:
            return yaml.safe_load(fh)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path.name}: not valid YAML: {exc}") from None


def _config_path(name: str, path: str | Path | None) -> Path:
    if path is not None:
        return Path(path)
    from causeway_core.paths import config_file

    return config_file(name)


def _top(data: Any, fname: str, allowed: set[str]) -> dict:
    if not isinstance(data, dict):
        raise ConfigError(f"{fname}: top level must be a mapping with keys {sorted(allowed)}")
    unknown = sorted(set(map(str, data)) - allowed)
    if unknown:
        raise ConfigError(f"{fname}: unknown top-level key(s) {unknown}; allowed: {sorted(allowed)}")
    return data


def load_gain_profiles(path: str | Path | None = None) -> dict[str, GainProfile]:
    """All profiles of ``gains.yaml`` (``profiles: {name: {position, approach, roll_max, gripper,
    [options]}}``); ``extends: OTHER`` starts a profile from another one's values (an option row
    on a head's calibrated gains)."""
    p = _config_path("gains.yaml", path)
    data = _top(_read_yaml(p), p.name, {"profiles"})
    profiles = data.get("profiles")
    if not isinstance(profiles, dict) or not profiles:
        raise ConfigError(f"{p.name}: profiles must be a non-empty mapping of name -> gains")
    out = {}
    for name, body in profiles.items():
        if not isinstance(body, dict):
            raise ConfigError(f"{p.name}: profiles.{name} must be a mapping")
        if "name" in body:
            raise ConfigError(f"{p.name}: profiles.{name}.name: the profile name is its key")
        base = body.get("extends")
        if base is not None:
            if base not in profiles or not isinstance(profiles[base], dict) or "extends" in profiles[base]:
                raise ConfigError(f"{p.name}: profiles.{name}.extends: {base!r} is not a profile without extends")
            body = {**profiles[base], **{k: v for k, v in body.items() if k != "extends"}}
        out[str(name)] = from_mapping(GainProfile, {"name": str(name), **body}, f"{p.name}: profiles.{name}")
    return out


def load_gain_profile(name: str, path: str | Path | None = None) -> GainProfile:
    """One named profile of ``gains.yaml``; unknown names raise, listing the known ones."""
    profiles = load_gain_profiles(path)
    if name not in profiles:
        raise ConfigError(f"gains.yaml: no gain profile {name!r}; known: {sorted(profiles)}")
    return profiles[name]


def load_schedule_config(path: str | Path | None = None) -> ScheduleConfig:
    """``schedule.yaml`` (top-level key ``schedule``) as a :class:`ScheduleConfig`."""
    p = _config_path("schedule.yaml", path)
    data = _top(_read_yaml(p), p.name, {"schedule"})
    return from_mapping(ScheduleConfig, data.get("schedule"), f"{p.name}: schedule")


def load_basin_config(path: str | Path | None = None) -> BasinConfig:
    """``basin.yaml`` (top-level keys ``tolerances``, ``gripper``, ``demonstrated_set``)."""
    p = _config_path("basin.yaml", path)
    data = _top(_read_yaml(p), p.name, {"tolerances", "gripper", "demonstrated_set"})
    return from_mapping(BasinConfig, data, f"{p.name}:")
