"""A policy bundle: everything the controller needs for one frozen policy, in one folder.

    <bundle>/
      config.json, model.safetensors, policy_*processor*.json ...   LeRobot save_pretrained output
      reentry/targets.yaml, reentry/demonstrated_sets.npz            T* and S_B(g) (reentry.py)
      causeway.yaml                                                  gain profile name, write site

The bundle also says how the policy is run: ``n_action_steps`` in ``config.json`` (LeRobot's own
field: actions executed from each decoded chunk before the next inference) is the controller's
re-planning period unless the caller overrides it (the policy node's ``n_action_steps`` parameter,
eval.yaml's ``protocol.n_action_steps``). A checkpoint without that field executes whole chunks.

The policy type in ``config.json`` ("type") selects the adapter module that builds a
:class:`causeway_core.policies.base.FrozenPolicy` from the folder; each such module exposes
a ``module:function`` with ``function(path, device) -> FrozenPolicy``. ``causeway.yaml`` may name
another one as ``adapter:`` (a user's own policy class; the module must be importable), and
``adapter_options:`` keyword arguments for it (e.g. ``tokenizer_path`` for pi05, offline).
"""

from __future__ import annotations

import dataclasses
import importlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import yaml

from causeway_core.config import BasinConfig, GainProfile, Neighbourhood, ScheduleConfig, load_gain_profile
from causeway_core.reentry import ReentryLibrary, load_tolerances
from causeway_core.tasks import TaskLibrary

# config.json "type" → "module:function" building the FrozenPolicy as function(path, device).
ADAPTERS = {
    "causeway_sim_vla": "causeway_core.policies.sim_vla.loading:frozen_sim_vla",
    "pi05": "causeway_core.policies.lerobot_pi05:PI05FrozenPolicy.from_pretrained",
}


@dataclass
class PolicyBundle:
    path: Path
    policy: object  # FrozenPolicy
    reentry: ReentryLibrary
    gains: GainProfile
    gain_profile: str
    n_action_steps: int  # actions executed per decoded chunk (config.json's, module docstring)
    basin_config: BasinConfig  # basin.yaml's, with the bundle's measured tolerances if it has them
    neighbourhood: Neighbourhood | None = None  # the measured handoff neighbourhood (None: schedule.yaml's)

    def schedule_config(self, base: ScheduleConfig) -> ScheduleConfig:
        """``base`` with the bundle's measured handoff neighbourhood, if it has one."""
        return base if self.neighbourhood is None else dataclasses.replace(base, neighbourhood=self.neighbourhood)


def _resolve(target: str):
    module_name, _, attr = target.partition(":")
    obj = importlib.import_module(module_name)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def policy_type(path: str | Path) -> str:
    cfg = Path(path) / "config.json"
    if not cfg.is_file():
        raise FileNotFoundError(f"{path} is not a LeRobot checkpoint folder (no config.json)")
    kind = json.loads(cfg.read_text()).get("type")
    if kind not in ADAPTERS:
        raise ValueError(f"{cfg}: policy type {kind!r} has no Causeway adapter (known: {sorted(ADAPTERS)})")
    return kind


def bundle_n_action_steps(path: str | Path, chunk_length: int) -> int:
    """``n_action_steps`` of the checkpoint's ``config.json``, checked against its chunk length;
    ``chunk_length`` when the file or the field is absent (a user's own adapter)."""
    cfg = Path(path) / "config.json"
    value = json.loads(cfg.read_text()).get("n_action_steps") if cfg.is_file() else None
    if value is None:
        return int(chunk_length)
    if not _fits_a_chunk(value, chunk_length):
        raise ValueError(f"{cfg}: n_action_steps must be an integer in [1, chunk length {chunk_length}], got {value!r}")
    return value


def _fits_a_chunk(value, chunk_length: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 1 <= value <= chunk_length


def resolve_n_action_steps(override: int | None, bundle: PolicyBundle) -> int:
    """The re-planning period a controller runs ``bundle`` with: ``override`` (None or 0: the
    bundle's own), which must fit in one chunk."""
    if not override:
        return bundle.n_action_steps
    chunk = int(bundle.policy.chunk_length)
    if not _fits_a_chunk(override, chunk):
        raise ValueError(f"n_action_steps must be 0 (the bundle's, {bundle.n_action_steps}) or an integer in "
                         f"[1, chunk length {chunk}], got {override!r}")
    return override


def load_bundle(
    path: str | Path,
    library: TaskLibrary,
    basin_config: BasinConfig,
    device: str = "cpu",
    gain_profile: str | None = None,
) -> PolicyBundle:
    """Load policy, re-entry data and gains from ``path`` (offline; nothing is downloaded)."""
    path = Path(path)
    meta = {}
    if (path / "causeway.yaml").is_file():
        meta = yaml.safe_load((path / "causeway.yaml").read_text()) or {}
    unknown = sorted(set(meta) - {"gain_profile", "adapter", "adapter_options"})
    if unknown:
        raise ValueError(f"{path / 'causeway.yaml'}: unknown keys {unknown}")
    build = _resolve(meta.get("adapter") or ADAPTERS[policy_type(path)])
    policy = build(path, device=device, **dict(meta.get("adapter_options") or {}))
    basin_config, neighbourhood = with_measured_tolerances(path, basin_config)
    reentry = ReentryLibrary.load(path / "reentry", library, basin_config)
    name = gain_profile or meta.get("gain_profile")
    if not name:
        raise ValueError(f"{path}: no gain profile (pass one or set gain_profile in causeway.yaml)")
    n_action_steps = bundle_n_action_steps(path, policy.chunk_length)
    return PolicyBundle(path, policy, reentry, load_gain_profile(name), name, n_action_steps, basin_config,
                        neighbourhood)


def with_measured_tolerances(path: str | Path, basin_config: BasinConfig) -> tuple[BasinConfig, Neighbourhood | None]:
    """``basin_config`` with the bundle's measured S_B(g) tolerances, and its handoff neighbourhood
    (``reentry/tolerances.yaml``; unchanged and None when the bundle has none)."""
    measured = load_tolerances(Path(path) / "reentry")
    if measured is None:
        return basin_config, None
    return dataclasses.replace(basin_config, tolerances=measured[0]), measured[1]


def write_bundle_extras(path: str | Path, dataset: str | Path | Sequence[str | Path], gain_profile: str,
                        tasks: Sequence[str] | None = None, scene: str | Path | None = None,
                        scene_overrides: str | Path | None = None) -> ReentryLibrary:
    """Turn a LeRobot checkpoint folder into a policy bundle: T* and S_B(g) from ``dataset`` (the
    demonstrations the policy learned from; several datasets — one per recording session — are read
    in order as one set of demonstrations) into ``reentry/``, and ``causeway.yaml``.

    With ``tasks``, only those tasks' T* and S_B(g) are (re)made from ``dataset``; the bundle's
    other tasks keep theirs (for a policy whose demonstrations of one task were replaced by others,
    e.g. fine-tuned on new corn demos). Each named task must have episodes in ``dataset``.

    ``scene`` (and ``scene_overrides``, per episode): the object poses of a dataset recorded on the
    robot, which has joints and actions only (``causeway_core.demos``; the EE pose is then FK)."""
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.demos import load_demonstrations
    from causeway_core.tasks import load_task_library

    path = Path(path)
    policy_type(path)  # a LeRobot checkpoint of a known type
    load_gain_profile(gain_profile)  # the profile exists
    library = load_task_library()
    basin_config = load_basin_config()
    datasets = [dataset] if isinstance(dataset, (str, Path)) else list(dataset)
    demos = [d for root in datasets for d in load_demonstrations(root, library, scene=scene, overrides=scene_overrides)]
    kept: dict = {}
    if tasks is not None:
        demonstrated = {d.task for d in demos}
        problems = [f"unknown task {t!r}" for t in tasks if t not in library] + \
            [f"no episodes of {t!r} in {', '.join(map(str, datasets))}" for t in tasks if t in library and t not in demonstrated]
        if problems:
            raise ValueError("tasks: " + "; ".join(problems))
        kept_basins = ReentryLibrary.load_basins(path / "reentry", library, basin_config)  # raises if none
        kept = dict(ReentryLibrary.from_basins({n: b for n, b in kept_basins.items() if n not in tasks},
                                               load_schedule_config().target_rule).items())
        demos = [d for d in demos if d.task in tasks]
    made = ReentryLibrary.from_demonstrations(demos, library, basin_config, load_schedule_config())
    reentry = ReentryLibrary({**kept, **dict(made.items())})  # the re-made tasks replace the kept ones
    reentry.save(path / "reentry")
    meta_path = path / "causeway.yaml"
    meta = yaml.safe_load(meta_path.read_text()) if meta_path.is_file() else {}
    meta = dict(meta or {}, gain_profile=gain_profile)
    meta_path.write_text(yaml.safe_dump(meta, sort_keys=True))
    return reentry


def retarget_bundle(path: str | Path) -> ReentryLibrary:
    """Re-make a bundle's T* by the current rule from the demonstrated sets M_B it already ships
    (``reentry/demonstrated_sets.npz``; no dataset needed), after a change of the T* rule."""
    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.tasks import load_task_library

    folder = Path(path) / "reentry"
    basin_config, _ = with_measured_tolerances(path, load_basin_config())
    basins = ReentryLibrary.load_basins(folder, load_task_library(), basin_config)
    reentry = ReentryLibrary.from_basins(basins, load_schedule_config().target_rule)
    reentry.save(folder)
    return reentry


def target_lines(reentry: ReentryLibrary) -> list[str]:
    """One line per task and phase: T* (offset, gripper state), support and spread, the basin size."""
    lines = []
    for name, entry in reentry.items():
        for ph, t in entry.targets.targets.items():
            off = ", ".join(f"{1000 * v:.0f}" for v in t.offset)
            lines.append(f"{name} {ph}: T* = {t.reference} + ({off}) mm, {t.gripper_label}, demonstration "
                         f"{t.source[0]} step {t.source[1]}; support {t.support:.0%} of {t.n_demonstrations}, "
                         f"spread {1000 * t.position_spread_m:.1f} mm / {t.rotation_spread_rad:.3f} rad; "
                         f"M_B {len(entry.basin.sets[ph])} states")
    return lines


def main(argv: list[str] | None = None) -> int:
    """``causeway bundle CKPT --dataset DATA --gain-profile NAME`` / ``causeway bundle CKPT --retarget``."""
    import argparse

    from causeway_core.targets import TargetRuleError

    parser = argparse.ArgumentParser(prog="causeway bundle", description=write_bundle_extras.__doc__.split("\n")[0])
    parser.add_argument("checkpoint", type=Path, help="LeRobot checkpoint folder (save_pretrained output)")
    parser.add_argument("--dataset", type=Path, nargs="+", help="LeRobotDataset(s) the policy was trained on "
                        "(several: read in order as one set of demonstrations)")
    parser.add_argument("--gain-profile", help="profile name in hardware_config/config/gains.yaml")
    parser.add_argument("--tasks", help="comma-separated task names: re-make only these tasks' T* and S_B(g) "
                        "from DATASET, keep the bundle's others")
    parser.add_argument("--retarget", action="store_true",
                        help="re-make T* by the current rule from the bundle's own demonstrated sets (no dataset)")
    # A dataset recorded on the robot (joints and actions only): where its objects were.
    parser.add_argument("--scene", type=Path, default=None, metavar="SCENE_YAML",
                        help="object poses for a dataset without observation.object_poses: the recording "
                             "session's scene file (hardware_config/config/<scene>.yaml, causeway_core/scene.py)")
    parser.add_argument("--scene-overrides", type=Path, default=None, metavar="YAML",
                        help="per-episode object poses replacing the scene file's (episodes: {index: objects})")
    args = parser.parse_args(argv)
    if args.scene_overrides is not None and args.scene is None:
        parser.error("--scene-overrides needs --scene")
    if args.scene_overrides is not None and len(args.dataset or ()) > 1:
        parser.error("--scene-overrides names episodes of one dataset: give one --dataset")
    if args.retarget and args.scene is not None:
        parser.error("--scene goes with --dataset, not --retarget")
    if args.retarget == bool(args.dataset or args.gain_profile or args.tasks):
        parser.error("give either --retarget, or --dataset and --gain-profile (with optional --tasks)")
    if not args.retarget and not (args.dataset and args.gain_profile):
        parser.error("--dataset and --gain-profile are both required to make a bundle")
    tasks = None if args.tasks is None else [t.strip() for t in args.tasks.split(",") if t.strip()]
    try:
        if args.retarget:
            reentry = retarget_bundle(args.checkpoint)
        else:
            reentry = write_bundle_extras(args.checkpoint, args.dataset, args.gain_profile, tasks,
                                          scene=args.scene, scene_overrides=args.scene_overrides)
    except TargetRuleError as e:
        parser.error(f"refused: {e}")
    except (ValueError, FileNotFoundError) as e:
        parser.error(str(e))
    print("\n".join(target_lines(reentry)))
    print(f"wrote {args.checkpoint / 'reentry'}" + ("" if args.retarget else f" and {args.checkpoint / 'causeway.yaml'}"))
    return 0
