"""``causeway train`` on a tiny LeRobotDataset (cpu-small), reload, and the generic write adapter."""

from __future__ import annotations

import json
import shutil

import pytest
import torch

pytestmark = pytest.mark.models


def _obs():
    g = torch.Generator().manual_seed(5)
    return {
        "observation.images.front": torch.rand(3, 32, 32, generator=g),
        "observation.images.wrist": torch.rand(3, 32, 32, generator=g),
        "observation.state": torch.randn(8, generator=g),
    }


def test_training_writes_a_documented_checkpoint(tiny_checkpoints, tiny_dataset):
    from causeway_core.policies.sim_vla.training_data import dataset_hash

    for head, path in tiny_checkpoints.items():
        names = {p.name for p in path.iterdir()}
        for required in ("config.json", "model.safetensors", "policy_preprocessor.json",
                         "policy_postprocessor.json", "instruction_embeddings.json", "TRAINING.md", "training.json"):
            assert required in names, (head, required)
        rec = json.loads((path / "training.json").read_text())
        assert rec["head"] == head and rec["seed"] == 1 and rec["steps"] == 20
        assert rec["dataset_sha256"] == dataset_hash(tiny_dataset)
        assert rec["frames"] == 80 and rec["episodes"] == 4
        assert rec["state_names"][-1] == "gripper"
        assert rec["command"].startswith("causeway train --head " + head)
        assert len(rec["loss_history"]) == 2


@pytest.mark.slow
def test_parallel_head_learns_the_language_dependent_action(tiny_dataset, tmp_path):
    """Trained long enough, dx follows the instruction (+0.01 button, -0.01 plate in the data)."""
    from causeway_core.policies.sim_vla.loading import load_sim_vla
    from causeway_core.policies.train import main

    out = tmp_path / "par"
    assert main(["--head", "parallel", "--dataset", str(tiny_dataset), "--steps", "150", "--log-every", "50",
                 "--output", str(out), "--device", "cpu"]) == 0
    hist = json.loads((out / "training.json").read_text())["loss_history"]
    assert hist[-1]["loss_mean_last100"] < hist[0]["loss_mean_last100"]
    loaded = load_sim_vla(out)
    a = loaded.chunk(_obs(), "press the button")[0, :, 0].mean()
    b = loaded.chunk(_obs(), "put the bowl on the plate")[0, :, 0].mean()
    assert a > 0.004 and b < -0.004, (float(a), float(b))


@pytest.mark.parametrize("head", ["parallel", "flow", "diffusion"])
def test_generic_adapter_drives_the_checkpoint(tiny_checkpoints, head):
    from causeway_core.policies.sim_vla.loading import frozen_sim_vla, load_sim_vla
    from causeway_core.write.site import DeltaInjection, frozen_parameters

    fp = frozen_sim_vla(tiny_checkpoints[head])
    assert fp.num_decoding_steps == {"parallel": 1, "flow": 10, "diffusion": 10}[head]
    ctx = fp.prepare(_obs(), "press the button")
    with torch.no_grad():
        bare = fp.unnormalize(fp.decode_from(ctx))
    # the adapter's chunk is the checkpoint's own (same noise seed → same chunk as LoadedSimVLA)
    loaded = load_sim_vla(tiny_checkpoints[head])
    with torch.random.fork_rng():
        torch.manual_seed(ctx.extras["seed"])
        own = loaded.chunk(_obs(), "press the button")
    assert torch.allclose(bare, own, atol=1e-5)
    with frozen_parameters(fp.root):
        delta = torch.zeros(fp.hidden_dim, requires_grad=True)
        with DeltaInjection(fp.site_modules(), fp.write_site, delta) as inj:
            chunk = fp.unnormalize(fp.decode_from(ctx))
        chunk[..., :3].sum().backward()
    assert inj.calls == [fp.num_decoding_steps]
    assert delta.grad is not None and delta.grad.norm() > 0
    assert all(p.grad is None for p in fp.root.parameters())
    with pytest.raises(ValueError, match="observation.state"):
        fp.decode({k: v for k, v in _obs().items() if k != "observation.state"}, "press the button")


@pytest.mark.parametrize("head", ["parallel", "flow", "diffusion"])
def test_adapter_encodes_the_context_once_and_decodes_like_the_policy(tiny_checkpoints, head):
    """The context encoder runs once per inference step (prepare), not in every decode, and the
    split decode is the policy's own predict_action_chunk bit for bit (same RNG draws)."""
    from causeway_core.policies.sim_vla.loading import frozen_sim_vla

    fp = frozen_sim_vla(tiny_checkpoints[head])
    calls = []
    handle = fp.policy.model.context_encoder.register_forward_hook(lambda *_: calls.append(1))
    try:
        ctx = fp.prepare(_obs(), "press the button")
        with torch.no_grad():  # as predict_action_chunk
            first, second = fp.decode_from(ctx), fp.decode_from(ctx)
    finally:
        handle.remove()
    assert len(calls) == 1
    assert torch.equal(first, second)
    torch.manual_seed(ctx.extras["seed"])
    fp.policy.reset()
    assert torch.equal(fp.policy.predict_action_chunk(ctx.batch), first)


def test_cpg_on_the_flow_head_mixes_velocities_per_step(tiny_checkpoints):
    """Sec. V-A: CPG on a flow-matching head is v_A + w (v_B − v_A) at each Euler step (both
    instructions' velocities at all K steps, not a mix of the two finished chunks); w = 0 and w = 1
    give the bare ℓ_A and ℓ_B chunks."""
    from causeway_core.baselines import CPGConfig, cpg_decode
    from causeway_core.policies.sim_vla.loading import frozen_sim_vla

    fp = frozen_sim_vla(tiny_checkpoints["flow"])
    assert fp.is_flow_matching and not frozen_sim_vla(tiny_checkpoints["diffusion"]).is_flow_matching
    a, b = "put the bowl on the plate", "press the button"
    velocity, calls = fp._velocity, []
    fp._velocity = lambda *args: calls.append(1) or velocity(*args)

    def cpg(w):
        torch.manual_seed(3)
        return cpg_decode(fp, _obs(), a, b, CPGConfig(weight=w))

    torch.manual_seed(3)
    ctx_b = fp.prepare(_obs(), b)
    ctx_a = fp.prepare(_obs(), a)
    ctx_a.extras["seed"] = ctx_b.extras["seed"]
    with torch.no_grad():
        chunk_a, chunk_b = fp.unnormalize(fp.decode_from(ctx_a)), fp.unnormalize(fp.decode_from(ctx_b))
    torch.testing.assert_close(cpg(0.0), chunk_a, rtol=1e-5, atol=1e-6)
    calls.clear()
    torch.testing.assert_close(cpg(1.0), chunk_b, rtol=1e-5, atol=1e-6)
    assert len(calls) == 2 * fp.num_decoding_steps


def test_train_rejects_a_missing_dataset(tmp_path):
    from causeway_core.policies.train import main

    with pytest.raises(FileNotFoundError, match="LeRobotDataset"):
        main(["--head", "flow", "--dataset", str(tmp_path / "nope"), "--steps", "1", "--output", str(tmp_path / "o")])


def _normaliser_stats(path):
    from causeway_core.policies.sim_vla.loading import load_sim_vla

    pre = load_sim_vla(path).preprocessor
    return next(step for step in pre.steps if getattr(step, "stats", None)).stats


def test_fine_tuning_starts_from_the_checkpoint_and_keeps_its_normalisation(tiny_checkpoints, tiny_dataset, tmp_path):
    """--init-from: the run starts from the checkpoint's weights (at a learning rate of 1e-9 one
    step leaves them in place) and keeps its normalisation stats, not those of the new demos
    (here with every action tripled); a checkpoint of another head is refused."""
    from causeway_core.policies.sim_vla.loading import load_sim_vla
    from causeway_core.policies.sim_vla.training_data import FrameTable, frame_stats, load_frame_table
    from causeway_core.policies.train import main

    base = load_frame_table(tiny_dataset, 32)
    tripled = base.action * 3.0
    new = FrameTable(**{**base.__dict__, "action": tripled, "source_hash": "c" * 64,
                        "stats": {**base.stats, "action": frame_stats(tripled)}}).with_observation_stride(2)
    new.save(tmp_path / "new.pt")
    init = tiny_checkpoints["flow"]
    out = tmp_path / "tuned"
    assert main(["--head", "flow", "--frames", str(tmp_path / "new.pt"), "--config", "cpu-small", "--steps", "1",
                 "--lr", "1e-9", "--init-from", str(init), "--output", str(out), "--device", "cpu"]) == 0
    before, after = load_sim_vla(init).policy.state_dict(), load_sim_vla(out).policy.state_dict()
    assert before.keys() == after.keys()
    for k in before:
        torch.testing.assert_close(after[k], before[k], rtol=0, atol=1e-6)
    kept, old = _normaliser_stats(out), _normaliser_stats(init)
    torch.testing.assert_close(kept["action"]["std"], old["action"]["std"])
    assert not torch.allclose(new.stats["action"]["std"], torch.as_tensor(old["action"]["std"]))
    rec = json.loads((out / "training.json").read_text())
    assert rec["init_from"] == str(init) and rec["lr"] == 1e-9
    assert (rec["frames"], rec["frames_with_images"]) == (len(new), new.num_observations) and len(new) > new.num_observations
    assert "fine-tuned from" in (out / "TRAINING.md").read_text()
    assert f"({new.num_observations} frames with images)" in (out / "TRAINING.md").read_text()
    with pytest.raises(SystemExit, match="is a flow head"):
        main(["--head", "parallel", "--frames", str(tmp_path / "new.pt"), "--config", "cpu-small", "--steps", "1",
              "--init-from", str(init), "--output", str(tmp_path / "x"), "--device", "cpu"])
    with pytest.raises(SystemExit, match="--lr must be positive"):
        main(["--head", "flow", "--frames", str(tmp_path / "new.pt"), "--config", "cpu-small", "--steps", "1",
              "--lr", "0", "--output", str(tmp_path / "y"), "--device", "cpu"])


def test_action_normalisation_is_the_checkpoints_unless_chosen(tiny_checkpoints, tiny_dataset, tmp_path):
    """--action-normalization: a fine-tune keeps the checkpoint's (mean-std here) by default; min_max
    is written into the config, the run's record and the postprocessor, which maps the normalised
    box [-1, 1] back onto the demos' action range."""
    from lerobot.configs import NormalizationMode

    from causeway_core.policies.sim_vla.loading import load_sim_vla
    from causeway_core.policies.train import main

    common = ["--head", "diffusion", "--dataset", str(tiny_dataset), "--config", "cpu-small", "--steps", "1",
              "--lr", "1e-9", "--init-from", str(tiny_checkpoints["diffusion"]), "--device", "cpu"]
    assert main(common + ["--output", str(tmp_path / "kept")]) == 0
    assert main(common + ["--action-normalization", "min_max", "--output", str(tmp_path / "mm")]) == 0
    kept, mm = load_sim_vla(tmp_path / "kept"), load_sim_vla(tmp_path / "mm")
    assert kept.policy.config.normalization_mapping["ACTION"] == NormalizationMode.MEAN_STD
    assert mm.policy.config.normalization_mapping["ACTION"] == NormalizationMode.MIN_MAX
    assert json.loads((tmp_path / "mm" / "training.json").read_text())["action_normalization"] == "min_max"
    stats = _normaliser_stats(tmp_path / "mm")["action"]
    box = torch.stack([-torch.ones(7), torch.ones(7)])[None]  # (1, 2, 7): the box's two corners
    torch.testing.assert_close(mm.postprocessor(box)[0], torch.stack([torch.as_tensor(stats["min"]),
                                                                      torch.as_tensor(stats["max"])]).float())
    with pytest.raises(SystemExit):
        main(common + ["--action-normalization", "quantiles", "--output", str(tmp_path / "bad")])


def test_ema_weights_average_the_trajectory_with_warm_up(tiny_checkpoints, tiny_dataset, tmp_path):
    """--ema-decay: the saved weights are the moving average, not the last step's. One step from a
    checkpoint with the warm-up decay min(0.5, 1/10) = 0.1 gives 0.1 w_0 + 0.9 w_1, where w_1 is what
    the same run saves without averaging (the average does not touch the optimisation)."""
    from causeway_core.policies.sim_vla.loading import load_sim_vla
    from causeway_core.policies.train import main

    init = tiny_checkpoints["diffusion"]
    common = ["--head", "diffusion", "--dataset", str(tiny_dataset), "--config", "cpu-small", "--steps", "1",
              "--lr", "1e-2", "--init-from", str(init), "--device", "cpu"]
    assert main(common + ["--output", str(tmp_path / "last")]) == 0
    assert main(common + ["--ema-decay", "0.5", "--output", str(tmp_path / "ema")]) == 0
    w0, w1 = load_sim_vla(init).policy.state_dict(), load_sim_vla(tmp_path / "last").policy.state_dict()
    averaged = load_sim_vla(tmp_path / "ema").policy.state_dict()
    moved = 0
    for k in w0:
        torch.testing.assert_close(averaged[k], 0.1 * w0[k] + 0.9 * w1[k], rtol=0, atol=1e-6)
        moved += not torch.allclose(w1[k], w0[k])
    assert moved > len(w0) // 2  # the step moved the weights, so the check above can fail
    rec = json.loads((tmp_path / "ema" / "training.json").read_text())
    assert rec["ema_decay"] == 0.5 and "weights: EMA, decay 0.5" in (tmp_path / "ema" / "TRAINING.md").read_text()
    with pytest.raises(SystemExit, match="--ema-decay must be in"):
        main(common + ["--ema-decay", "1", "--output", str(tmp_path / "bad")])


def test_frame_tables_concatenate_with_episode_bounds_tasks_and_recomputed_stats(tiny_dataset, tmp_path):
    """Demos collected in several runs (different seeds) train as one table: episode ends shift
    by the frames before them, instructions are matched by text, stats cover every frame, and
    the save/load round trip keeps it."""
    from causeway_core.policies.sim_vla.training_data import FrameTable, load_frame_table

    a = load_frame_table(tiny_dataset, 32)
    b = FrameTable(**{**a.__dict__, "tasks": list(reversed(a.tasks)), "task_index": 1 - a.task_index,
                      "action": a.action * 3.0, "source_hash": "b" * 64})
    both = FrameTable.concat([a, b])
    n = len(a)
    assert len(both) == 2 * n and both.num_episodes == 2 * a.num_episodes
    assert torch.equal(both.episode_end[n:], a.episode_end + n)
    assert both.tasks == a.tasks
    assert [both.tasks[i] for i in both.task_index[n:].tolist()] == [b.tasks[i] for i in b.task_index.tolist()]
    torch.testing.assert_close(both.stats["action"]["mean"], torch.cat([a.action, b.action]).mean(0))
    assert int(both.stats["action"]["count"]) == 2 * n
    assert both.source_hash not in (a.source_hash, b.source_hash)
    both.save(tmp_path / "both.pt")
    again = FrameTable.load(tmp_path / "both.pt")
    assert torch.equal(again.images["observation.images.front"], both.images["observation.images.front"])
    bad = FrameTable(**{**a.__dict__, "images": {k: v[:, :, :16, :16] for k, v in a.images.items()}})
    with pytest.raises(ValueError, match="image shape"):
        FrameTable.concat([a, bad])


def test_observation_stride_keeps_every_action_and_samples_only_observed_frames(tiny_dataset, tmp_path):
    """A table that keeps the images of every second step still trains on whole action chunks:
    samples start only at frames with images, and each sample's image, state and action chunk
    are those of its own frame, also after concat and a save/load round trip."""
    from causeway_core.policies.sim_vla.training_data import FrameTable, load_frame_table

    full = load_frame_table(tiny_dataset, 32)
    half = full.with_observation_stride(2)
    steps = full.episode_steps()
    assert torch.equal(half.observed_rows, torch.nonzero(steps % 2 == 0).flatten())
    assert len(half) == len(full) and half.num_observations < len(full)
    key = "observation.images.front"
    assert torch.equal(half.images[key], full.images[key][half.observed_rows])
    both = FrameTable.concat([half, full])  # a partial and a full table
    assert both.num_observations == half.num_observations + len(full)
    assert torch.equal(both.observed_rows[half.num_observations:], torch.arange(len(full)) + len(full))
    both.save(tmp_path / "both.pt")
    again = FrameTable.load(tmp_path / "both.pt")
    assert torch.equal(again.observed_rows, both.observed_rows)
    assert torch.equal(again.images[key], both.images[key])
    gen = torch.Generator().manual_seed(0)
    batch = again.sample(64, 4, gen, torch.device("cpu"))
    everything = FrameTable.concat([full, full])
    for b in range(64):  # find each sample's frame by its image, then check its state and actions
        img = (batch[key][b] * 255).round().to(torch.uint8)
        rows = [r for r in again.observed_rows.tolist() if torch.equal(everything.images[key][r], img)]
        assert rows, "a sampled image is not an observed frame's"
        r = rows[0]
        assert torch.equal(batch["observation.state"][b], everything.state[r])
        end = int(everything.episode_end[r])
        want = everything.action[[min(r + i, end - 1) for i in range(4)]]
        assert torch.equal(batch["action"][b], want)
    with pytest.raises(ValueError, match="stride"):
        full.with_observation_stride(0)


def test_without_task_drops_that_tasks_episodes_and_keeps_the_rest_aligned(tiny_dataset):
    """``without_task``: the frames of the other instructions, in order, each with its own image,
    state, action and episode end, also on a strided table; the record of the cut is in the hash."""
    from causeway_core.policies.sim_vla.training_data import FrameTable, load_frame_table

    full = load_frame_table(tiny_dataset, 32).with_observation_stride(2)
    task = full.tasks[int(full.task_index[0])]
    cut = full.without_task(task)
    kept = torch.nonzero(full.task_index != full.tasks.index(task)).flatten()
    assert 0 < len(cut) == kept.numel() < len(full)
    assert torch.equal(cut.action, full.action[kept]) and torch.equal(cut.state, full.state[kept])
    assert task not in [cut.tasks[i] for i in cut.task_index.tolist()]
    key = "observation.images.front"
    for new_row, old_row in zip(cut.observed_rows.tolist(), [r for r in full.observed_rows.tolist() if r in set(kept.tolist())]):
        assert torch.equal(cut.images[key][cut.observed_rows.tolist().index(new_row)],
                           full.images[key][full.observed_rows.tolist().index(old_row)])
        assert int(kept[new_row]) == old_row
    # episode ends: every frame's end is the first frame after its own episode in the cut table
    for i in range(len(cut)):
        old_end = int(full.episode_end[kept[i]])
        assert int(cut.episode_end[i]) == int((kept < old_end).sum())
    assert cut.source_hash == f"{full.source_hash}-without:{task}"
    assert cut.num_episodes < full.num_episodes
    assert isinstance(FrameTable.concat([cut, full]), FrameTable)
    with pytest.raises(ValueError, match="no episodes"):
        cut.without_task(task)


def test_average_of_two_fine_tunes_is_their_mean_and_loads(tiny_checkpoints, tiny_dataset, tmp_path):
    """causeway average (a model soup): two fine-tunes of one checkpoint average tensor by tensor,
    the result loads like any checkpoint, keeps the first folder's other files and
    records its parts; checkpoints of another head or other normalisation stats are refused and
    nothing is written."""
    from safetensors.torch import load_file, save_file

    from causeway_core.policies.average import main as average
    from causeway_core.policies.sim_vla.loading import load_sim_vla
    from causeway_core.policies.train import main

    init = tiny_checkpoints["diffusion"]
    common = ["--head", "diffusion", "--dataset", str(tiny_dataset), "--config", "cpu-small", "--steps", "2",
              "--lr", "1e-2", "--init-from", str(init), "--device", "cpu"]
    assert main(common + ["--seed", "1", "--output", str(tmp_path / "a")]) == 0
    assert main(common + ["--seed", "2", "--output", str(tmp_path / "b")]) == 0
    (tmp_path / "a" / "causeway.yaml").write_text("gain_profile: diffusion\n")  # a bundle stays a bundle
    assert average([str(tmp_path / "a"), str(tmp_path / "b"), "--output", str(tmp_path / "soup")]) == 0
    wa, wb = load_sim_vla(tmp_path / "a").policy.state_dict(), load_sim_vla(tmp_path / "b").policy.state_dict()
    soup = load_sim_vla(tmp_path / "soup").policy.state_dict()
    differ = 0
    for k in wa:
        torch.testing.assert_close(soup[k], (wa[k] + wb[k]) / 2, rtol=0, atol=1e-7)
        differ += not torch.equal(wa[k], wb[k])
    assert differ > len(wa) // 2  # the two seeds moved the weights apart, so the check above can fail
    assert (tmp_path / "soup" / "causeway.yaml").read_text() == "gain_profile: diffusion\n"
    rec = json.loads((tmp_path / "soup" / "training.json").read_text())
    assert [p["path"] for p in rec["averaged"]] == [str(tmp_path / "a"), str(tmp_path / "b")]
    assert rec["averaged"][1]["training"]["seed"] == 2
    with pytest.raises(SystemExit, match="config.json differs"):
        average([str(tmp_path / "a"), str(tiny_checkpoints["flow"]), "--output", str(tmp_path / "bad")])
    other = tmp_path / "other_stats"  # b, as if trained on a dataset with other action stats
    shutil.copytree(tmp_path / "b", other)
    for f in other.glob("policy_*processor*.safetensors"):
        stats = load_file(str(f))
        save_file({k: v * 1.5 if k == "action.mean" else v for k, v in stats.items()}, str(f))
    with pytest.raises(SystemExit, match="different normalisation stats"):
        average([str(tmp_path / "a"), str(other), "--output", str(tmp_path / "bad")])
    assert not (tmp_path / "bad").exists()
    with pytest.raises(SystemExit, match="exists"):
        average([str(tmp_path / "a"), str(tmp_path / "b"), "--output", str(tmp_path / "soup")])
