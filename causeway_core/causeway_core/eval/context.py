"""What one evaluation worker holds: the sim world, the policy bundle, configs (built once per process).

A :class:`ContextSpec` is small and picklable (it travels to local worker processes and Ray
workers); :func:`get_context` builds the :class:`EvalContext` from it once per process and caches
it. The policy comes from a policy bundle (:mod:`causeway_core.bundle`: checkpoint + reentry/ +
causeway.yaml) — the same loader the ROS policy node uses.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from causeway_core.eval.config import EvalConfig


@dataclass(frozen=True)
class ContextSpec:
    """bundle: policy bundle folder; label: name of the policy in the results (e.g. "flow");
    config: the evaluation config; device: torch device for the policy; gain_profile: override
    of causeway.yaml's profile (None: the bundle's); objects: where the controller's object poses
    come from (eval.objects: ground_truth, or tags — the robot's tag_localizer)."""

    bundle: str
    label: str
    config: EvalConfig
    device: str = "cpu"
    gain_profile: str | None = None
    objects: str = "ground_truth"


@dataclass
class EvalContext:
    spec: ContextSpec
    world: Any  # sim_bridge.world.SimWorld
    kinematics: Any  # causeway_core.kinematics.XArm6Kinematics
    library: Any  # TaskLibrary
    policy: Any  # FrozenPolicy
    reentry: Any  # ReentryLibrary
    gains: Any  # GainProfile
    gain_profile: str
    n_action_steps: int  # protocol.n_action_steps, or the bundle's
    schedule_config: Any
    basin_config: Any
    dev_untrained: bool
    state_normaliser: Any = None  # (mean, std) of observation.state, eval.handoff.state_normaliser
    provenance: dict = dataclasses.field(default_factory=dict)  # bundle_digest, code_digest, target_rule
    notes: tuple[str, ...] = ()
    tag_objects: Any = None  # eval.objects.TagObjects when spec.objects == "tags"
    safety: Any = None  # causeway_core.safety.SafetyConfig (safety.yaml), read once per context

    @property
    def config(self) -> EvalConfig:
        return self.spec.config


#: What a bundle's digest covers (those present): the weights, their configs, T*, M_B, the
#: measured tolerances, the gain profile's name.
BUNDLE_FILES = ("config.json", "model.safetensors", "causeway.yaml", "reentry/targets.yaml",
                "reentry/demonstrated_sets.npz", "reentry/tolerances.yaml")


def _digest(paths) -> str:
    import hashlib

    h = hashlib.sha256()
    for path in paths:
        h.update(str(path.name).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:12]


def bundle_digest(bundle: str | Path) -> str:
    """Digest of the bundle's files that decide its behaviour (:data:`BUNDLE_FILES`)."""
    root = Path(bundle)
    return _digest(root / f for f in BUNDLE_FILES if (root / f).is_file())


def code_digest() -> str:
    """Digest of the code and configuration a trial runs: every ``.py`` of causeway_core and
    sim_bridge and every YAML of hardware_config/config (works in a copied tree without git)."""
    from causeway_core.paths import REPO_ROOT

    files = sorted([*(REPO_ROOT / "causeway_core" / "causeway_core").rglob("*.py"),
                    *(REPO_ROOT / "sim_bridge" / "sim_bridge").rglob("*.py"),
                    *(REPO_ROOT / "hardware_config" / "config").glob("*.yaml")])
    return _digest(f for f in files if "__pycache__" not in f.parts)


def load_policy_bundle(path: str | Path, library, basin_config, device: str, gain_profile: str | None):
    """``causeway_core.bundle.load_bundle`` (the ROS node's loader); returns (bundle, notes)."""
    from causeway_core import bundle as bundle_mod

    return bundle_mod.load_bundle(path, library, basin_config, device=device, gain_profile=gain_profile), []


def build_context(spec: ContextSpec) -> EvalContext:
    import torch

    from causeway_core.bundle import resolve_n_action_steps
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.eval.demos import is_dev_bundle
    from causeway_core.eval.handoff import state_normaliser
    from causeway_core.safety import SafetyConfig
    from causeway_core.tasks import load_task_library
    from sim_bridge.world import SimWorld

    torch.set_num_threads(1)  # determinism across processes, and fair sharing of the cores
    library = load_task_library()
    bundle, notes = load_policy_bundle(spec.bundle, library, load_basin_config(), spec.device, spec.gain_profile)
    basin_config, schedule_config = bundle.basin_config, bundle.schedule_config(load_schedule_config())
    world = SimWorld(render=True)
    size = spec.config.render.size
    if size is not None:
        world.cameras = {n: dataclasses.replace(c, width=size, height=size) for n, c in world.cameras.items()}
    return EvalContext(spec=spec, world=world, kinematics=world.kin, library=library, policy=bundle.policy,
                       reentry=bundle.reentry, gains=bundle.gains, gain_profile=bundle.gain_profile,
                       n_action_steps=resolve_n_action_steps(spec.config.protocol.n_action_steps, bundle),
                       schedule_config=schedule_config, basin_config=basin_config,
                       dev_untrained=is_dev_bundle(spec.bundle), state_normaliser=state_normaliser(spec.bundle),
                       provenance={"bundle_digest": bundle_digest(spec.bundle), "code_digest": code_digest(),
                                   "target_rule": sorted({t.rule for e in bundle.reentry.values()
                                                          for t in e.targets.targets.values()}),
                                   **({} if spec.objects == "ground_truth" else {"objects": spec.objects})},
                       notes=tuple(notes), tag_objects=_object_source(spec.objects, world),
                       safety=SafetyConfig.load())


def _object_source(objects: str, world):
    from causeway_core.eval.objects import SOURCES, TagObjects

    if objects not in SOURCES:
        raise ValueError(f"objects {objects!r}: choose from {list(SOURCES)}")
    return TagObjects(world) if objects == "tags" else None


_CACHE: dict[ContextSpec, EvalContext] = {}


def get_context(spec: ContextSpec) -> EvalContext:
    """The process's context for ``spec`` (built on first use)."""
    ctx = _CACHE.get(spec)
    if ctx is None:
        ctx = _CACHE[spec] = build_context(spec)
    return ctx


def worker_info() -> dict[str, Any]:
    return {"pid": os.getpid()}
