"""Expert demonstrations in the sim, and a development bundle holding an UNTRAINED sim VLA.

``expert_demonstration`` rolls the scripted expert (sim_bridge.expert) for one task and records a
:class:`causeway_core.state.Demonstration` (TCP pose, measured / commanded closure, object
positions per 10 Hz step) — the input of T* and S_B(g) (paper Sec. III-B, IV-A).

``make_dev_bundle`` writes a policy bundle (causeway_core.bundle layout) around a *randomly
initialised* SimVLA of the requested head, with normalisation stats and re-entry data from expert
demonstrations. It exists so the harness can be developed and CI-tested before trained
checkpoints exist. Its numbers are meaningless; the folder carries ``DEV_UNTRAINED.md`` and
every report built from it says so.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from causeway_core.observation import STATE_DIM, policy_state
from causeway_core.state import Demonstration

DEV_MARKER = "DEV_UNTRAINED.md"


@dataclass
class ExpertRollout:
    demo: Demonstration
    states: np.ndarray  # (T, STATE_DIM) observation.state (causeway_core.observation layout)
    actions: np.ndarray  # (T, 7) expert actions
    success: bool


def expert_demonstration(world, task: str, init_index: int, seed: int, max_steps: int = 300) -> ExpertRollout:
    """One scripted-expert episode of ``task`` from initial state (k, seed), rendering off."""
    from sim_bridge.expert import ScriptedExpert

    expert = ScriptedExpert()
    world.reset(task, init_index, seed, render=False)
    expert.reset(task)
    pos, rot, grip, cmd, states, actions = [], [], [], [], [], []
    objs: dict[str, list] = {}
    success = False
    for _ in range(max_steps):
        p, R = world.ee_pose()
        a = np.asarray(expert.act(world), dtype=float)
        pos.append(p)
        rot.append(R)
        grip.append(world.gripper_closure())
        cmd.append(float(np.clip(a[6], 0.0, 1.0)))
        for name, (op, _q) in world.object_poses().items():
            objs.setdefault(name, []).append(op)
        states.append(policy_state(world.arm_q(), world.gripper_closure()))
        actions.append(a)
        world.step(a, render=False)
        if world.success(task):
            success = True
            if expert.phase == "DONE" or task == "button":
                break
        if expert.phase == "DONE":
            break
    demo = Demonstration(task, np.array(pos), np.array(rot), np.array(grip), np.array(cmd),
                         {n: np.array(v) for n, v in objs.items()})
    return ExpertRollout(demo, np.array(states, dtype=np.float32), np.array(actions, dtype=np.float32), success)


def expert_rollouts(world, tasks: Iterable[str], init_indices: Iterable[int], seeds: Iterable[int]) -> list[ExpertRollout]:
    """Successful expert episodes only (a failed demonstration is not a demonstration)."""
    out = []
    for task in tasks:
        for k in init_indices:
            for s in seeds:
                r = expert_demonstration(world, task, k, s)
                if r.success:
                    out.append(r)
    return out


def make_dev_bundle(out: str | Path, head: str = "flow", init_indices: Iterable[int] = range(4),
                    seeds: Iterable[int] = (100,), image_size: int = 32, seed: int = 0) -> Path:
    """Write a development bundle with an UNTRAINED SimVLA (see module docstring)."""
    import torch
    import yaml
    from lerobot.configs.types import FeatureType, PolicyFeature

    from causeway_core.config import load_basin_config, load_schedule_config
    from causeway_core.policies.sim_vla import SimVLAConfig, SimVLAPolicy, make_sim_vla_pre_post_processors
    from causeway_core.policies.sim_vla.instruction_encoder import SHARED_INSTRUCTION_ENCODER, InstructionEncoder
    from causeway_core.reentry import ReentryLibrary
    from causeway_core.tasks import load_task_library
    from sim_bridge.world import SimWorld

    out = Path(out)
    library = load_task_library()
    world = SimWorld(render=False)
    rollouts = expert_rollouts(world, list(library), list(init_indices), list(seeds))
    if not rollouts:
        raise RuntimeError("the scripted expert produced no successful demonstration")
    reentry = ReentryLibrary.from_demonstrations([r.demo for r in rollouts], library, load_basin_config(),
                                                 load_schedule_config())
    states = np.concatenate([r.states for r in rollouts])
    actions = np.concatenate([r.actions for r in rollouts])

    def stats(x: np.ndarray) -> dict:
        return {"mean": torch.tensor(x.mean(0)), "std": torch.tensor(np.maximum(x.std(0), 1e-3)),
                "min": torch.tensor(x.min(0)), "max": torch.tensor(x.max(0))}

    inputs = {f"observation.images.{c}": PolicyFeature(FeatureType.VISUAL, (3, image_size, image_size))
              for c in ("front", "wrist")}
    inputs["observation.state"] = PolicyFeature(FeatureType.STATE, (STATE_DIM,))
    cfg = SimVLAConfig(head_type=head, input_features=inputs,
                       output_features={"action": PolicyFeature(FeatureType.ACTION, (7,))}, device="cpu",
                       chunk_size=16, n_action_steps=8, image_size=image_size, dim_model=32, dim_action=32,
                       n_heads=4, n_context_layers=1, n_decoder_layers=3, write_layer=1,
                       num_flow_steps=3, num_ddim_steps=3)
    torch.manual_seed(seed)
    policy = SimVLAPolicy(cfg)
    out.mkdir(parents=True, exist_ok=True)
    policy.save_pretrained(out)
    pre, post = make_sim_vla_pre_post_processors(cfg, {"observation.state": stats(states), "action": stats(actions)})
    pre.save_pretrained(out)
    post.save_pretrained(out)
    emb = InstructionEncoder()
    for task in library.values():
        for text in task.phrasings():
            emb._cache[text] = SHARED_INSTRUCTION_ENCODER.encode([text])[0]
    emb.save(out / "instruction_embeddings.json")
    reentry.save(out / "reentry")
    (out / "causeway.yaml").write_text(yaml.safe_dump({"gain_profile": head}))
    (out / DEV_MARKER).write_text(
        "# Development bundle: UNTRAINED policy\n\n"
        f"A randomly initialised SimVLA ({head} head, seed {seed}); normalisation stats and re-entry data\n"
        f"from {len(rollouts)} scripted-expert demonstrations. Numbers produced with it are meaningless\n"
        "and must never be reported as results.\n")
    return out


def is_dev_bundle(path: str | Path) -> bool:
    return (Path(path) / DEV_MARKER).is_file()
