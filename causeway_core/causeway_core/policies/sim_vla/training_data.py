"""In-memory frame table of a LeRobotDataset for training the sim VLA policies (imitation, Sec. III-A).

The sim demo datasets are small (tens of thousands of frames), so every frame is decoded once
through ``LeRobotDataset.__getitem__`` (LeRobot's own image/video decoding), resized to the model's
``image_size`` and kept as uint8. Action chunks follow LeRobot's ``delta_timestamps`` semantics:
the target for frame i is actions i .. i+H-1 of the same episode; steps past the episode end repeat
the last action and are flagged in ``action_is_pad`` (excluded from the loss).

The table can be saved/loaded (``torch.save``) so a machine without the dataset's decoders can
train on exactly the same frames; it records the hash of the dataset it came from. A table may
keep the camera images of only some frames (``observed_rows``, e.g. every second step of each
episode, :meth:`FrameTable.with_observation_stride`): those are the training observations, while
the action chunks still read every frame's action. Consecutive 10 Hz frames are nearly the same
picture, and the images are what makes a table too large to carry to the training machine.
"""

from __future__ import annotations

import hashlib
import lzma
from dataclasses import dataclass
from pathlib import Path

import torch
import torch.nn.functional as F


def dataset_hash(root: str | Path) -> str:
    """sha256 over the relative paths and bytes of every file of a dataset folder (sorted)."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"dataset folder {root} does not exist")
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(root)).encode())
        with open(path, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


@dataclass
class FrameTable:
    """All frames of a dataset. images[key]: (M, 3, s, s) uint8 of the frames ``observed_rows``
    (M of the N; all of them when ``observed_rows`` is None); state (N, S); action (N, 7)."""

    images: dict[str, torch.Tensor]
    state: torch.Tensor
    action: torch.Tensor
    episode_end: torch.Tensor  # (N,) exclusive end index (global) of each frame's episode
    task_index: torch.Tensor  # (N,) into ``tasks``
    tasks: list[str]
    stats: dict[str, dict[str, torch.Tensor]]  # LeRobot dataset stats (state/action used)
    features: dict  # LeRobot feature dict of the dataset (for the policy's input/output features)
    source_hash: str
    num_episodes: int
    observed_rows: torch.Tensor | None = None  # (M,) increasing frame indices that have images

    def __len__(self) -> int:
        return int(self.state.shape[0])

    @property
    def num_observations(self) -> int:
        """Frames a training sample can start from (those with camera images)."""
        return len(self) if self.observed_rows is None else int(self.observed_rows.numel())

    def _rows(self) -> torch.Tensor:
        return torch.arange(len(self)) if self.observed_rows is None else self.observed_rows.cpu()

    def episode_steps(self) -> torch.Tensor:
        """(N,) step index of every frame within its episode."""
        end = self.episode_end.cpu()
        start = torch.zeros_like(end)
        bounds = torch.unique(end)
        for s, e in zip(torch.cat([bounds.new_zeros(1), bounds[:-1]]).tolist(), bounds.tolist()):
            start[s:e] = s
        return torch.arange(len(end)) - start

    def with_observation_stride(self, stride: int) -> "FrameTable":
        """The table keeping the images of steps 0, stride, 2·stride … of each episode only (every
        frame's state and action stay, so action chunks are unchanged)."""
        if stride < 1:
            raise ValueError(f"observation stride must be >= 1, got {stride}")
        rows = self._rows()
        keep = (self.episode_steps()[rows] % stride) == 0
        out = dict(self.__dict__)
        out["images"] = {k: v[keep.to(v.device)] for k, v in self.images.items()}
        out["observed_rows"] = rows[keep]
        return FrameTable(**out)

    def without_task(self, task: str) -> "FrameTable":
        """The table without the episodes of instruction ``task`` (to replace one task's demos with
        others collected differently); ``source_hash`` records the cut, and the state/action stats
        are recomputed over the frames kept."""
        task_index, episode_end = self.task_index.cpu(), self.episode_end.cpu()
        if task not in self.tasks or not bool((task_index == self.tasks.index(task)).any()):
            raise ValueError(f"no episodes of {task!r} in this table (tasks: {self.tasks})")
        keep = task_index != self.tasks.index(task)  # (N,) frames kept
        new_index = torch.cumsum(keep.long(), 0) - 1  # old frame -> new frame
        rows = self._rows()
        keep_obs = keep[rows]
        out = dict(self.__dict__)
        out.update(
            images={k: v[keep_obs.to(v.device)] for k, v in self.images.items()},
            state=self.state[keep.to(self.state.device)], action=self.action[keep.to(self.action.device)],
            episode_end=new_index[episode_end[keep] - 1] + 1, task_index=task_index[keep],
            num_episodes=int(torch.unique(episode_end[keep]).numel()),
            observed_rows=None if self.observed_rows is None else new_index[rows[keep_obs]],
            source_hash=f"{self.source_hash}-without:{task}",
        )
        out["stats"] = {**self.stats, "observation.state": frame_stats(out["state"].cpu()),
                        "action": frame_stats(out["action"].cpu())}
        return FrameTable(**out)

    def to(self, device: torch.device) -> "FrameTable":
        """The table with its tensors on ``device`` (uint8 frames stay uint8): on a GPU the whole
        table (≈ 0.5 GB at 80 px) fits, so batches are gathered there without host copies."""
        moved = dict(self.__dict__)
        moved["images"] = {k: v.to(device) for k, v in self.images.items()}
        if self.observed_rows is not None:
            moved["observed_rows"] = self.observed_rows.to(device)
        for key in ("state", "action", "episode_end", "task_index"):
            moved[key] = getattr(self, key).to(device)
        return FrameTable(**moved)

    def sample(self, n: int, chunk: int, generator: torch.Generator, device: torch.device,
               shift_px: int = 0) -> dict:
        """A random training batch (unnormalised): images float [0,1], state, action chunk, pads, task.

        ``generator`` is a CPU generator (the draws do not depend on where the table lives)."""
        home = self.state.device
        obs = torch.randint(0, self.num_observations, (n,), generator=generator)  # into the images
        shifts = torch.randint(0, 2 * shift_px + 1, (len(self.images), 2, n), generator=generator) if shift_px else None
        obs = obs.to(home)
        idx = obs if self.observed_rows is None else self.observed_rows[obs]  # into the frames
        task_index = self.task_index[idx.to(self.task_index.device)].tolist()
        offs = idx[:, None] + torch.arange(chunk, device=home)[None]
        end = self.episode_end[idx][:, None]
        pad = offs >= end
        offs = torch.minimum(offs, end - 1)
        batch = {}
        for c, (key, img) in enumerate(self.images.items()):
            x = img[obs].to(device, non_blocking=True).float() / 255.0
            if shifts is not None:
                x = random_shift(x, shift_px, shifts[c].to(device))
            batch[key] = x
        batch["observation.state"] = self.state[idx].to(device)
        batch["action"] = self.action[offs].to(device)
        batch["action_is_pad"] = pad.to(device)
        batch["task"] = [self.tasks[t] for t in task_index]
        return batch

    @staticmethod
    def concat(tables: "list[FrameTable]") -> "FrameTable":
        """One table of several datasets' frames (e.g. demos collected with different seeds), in
        order. Cameras, image size and features must agree; instructions are matched by text; the
        state/action stats are recomputed over all frames (LeRobot's keys: min, max, mean, std,
        count, q01 … q99); ``source_hash`` = sha256 over the parts' hashes, in order."""
        if not tables:
            raise ValueError("FrameTable.concat needs at least one table")
        if len(tables) == 1:
            return tables[0]
        first = tables[0]
        for t in tables[1:]:
            if list(t.images) != list(first.images):
                raise ValueError(f"frame tables have different cameras: {list(first.images)} vs {list(t.images)}")
            for k in first.images:
                if t.images[k].shape[1:] != first.images[k].shape[1:]:
                    raise ValueError(f"camera {k!r}: image shape {tuple(t.images[k].shape[1:])} "
                                     f"vs {tuple(first.images[k].shape[1:])}")
            for k in ("observation.state", "action"):
                if tuple(t.features[k]["shape"]) != tuple(first.features[k]["shape"]):
                    raise ValueError(f"feature {k!r} has shape {t.features[k]['shape']} vs {first.features[k]['shape']}")
        tasks = list(first.tasks)
        for t in tables[1:]:
            tasks += [x for x in t.tasks if x not in tasks]
        offsets, total = [], 0
        for t in tables:
            offsets.append(total)
            total += len(t)
        state = torch.cat([t.state for t in tables])
        action = torch.cat([t.action for t in tables])
        partial = any(t.observed_rows is not None for t in tables)
        return FrameTable(
            images={k: torch.cat([t.images[k] for t in tables]) for k in first.images},
            state=state, action=action,
            episode_end=torch.cat([t.episode_end + off for t, off in zip(tables, offsets)]),
            task_index=torch.cat([torch.as_tensor([tasks.index(x) for x in t.tasks])[t.task_index] for t in tables]),
            tasks=tasks,
            stats={"observation.state": frame_stats(state), "action": frame_stats(action)},
            features=first.features,
            source_hash=hashlib.sha256("+".join(t.source_hash for t in tables).encode()).hexdigest(),
            num_episodes=sum(t.num_episodes for t in tables),
            observed_rows=torch.cat([t._rows() + off for t, off in zip(tables, offsets)]) if partial else None,
        )

    def save(self, path: str | Path) -> None:
        """torch.save of the table, each camera's uint8 frames LZMA-compressed in "step order"
        (frame k of every episode of a task next to each other: nearly identical renders, so the
        compressor sees the repetition), which lets the table travel to a training machine."""
        data = dict(self.__dict__)
        order = self._step_order()
        data["images"] = {
            k: (tuple(v.shape), torch.frombuffer(bytearray(lzma.compress(v[order].contiguous().numpy().tobytes(),
                                                                          preset=6)), dtype=torch.uint8))
            for k, v in self.images.items()
        }
        data["image_order"] = order
        torch.save(data, path)

    def _step_order(self) -> torch.Tensor:
        """Order of the stored images: by task, then step within the episode (stable)."""
        rows = self._rows()
        key = self.task_index.cpu().long()[rows] * (10 ** 6) + self.episode_steps()[rows]
        return torch.argsort(key, stable=True)

    @staticmethod
    def load(path: str | Path) -> "FrameTable":
        data = torch.load(path, weights_only=False)
        data.setdefault("observed_rows", None)  # tables saved before observation strides
        order = data.pop("image_order")
        images = {}
        for k, (shape, blob) in data["images"].items():
            packed = torch.frombuffer(bytearray(lzma.decompress(blob.numpy().tobytes())), dtype=torch.uint8)
            frames = torch.empty(shape, dtype=torch.uint8)
            frames[order] = packed.reshape(shape)
            images[k] = frames
        data["images"] = images
        return FrameTable(**data)


def frame_stats(x: torch.Tensor) -> dict[str, torch.Tensor]:
    """LeRobot's per-feature stats keys over all frames of ``x`` (N, F): min, max, mean, std
    (population), count, q01, q10, q50, q90, q99."""
    x = x.double()
    out = {"min": x.min(0).values, "max": x.max(0).values, "mean": x.mean(0), "std": x.std(0, unbiased=False),
           "count": torch.tensor([x.shape[0]])}
    for q in (1, 10, 50, 90, 99):
        out[f"q{q:02d}"] = torch.quantile(x, q / 100.0, dim=0)
    return {k: v.float() if v.is_floating_point() else v for k, v in out.items()}


def random_shift(x: torch.Tensor, pad: int, offsets: torch.Tensor) -> torch.Tensor:
    """DrQ-style augmentation: replicate-pad by ``pad`` px and crop back at a per-image offset.

    ``offsets``: (2, B) integers in [0, 2·pad] (rows, columns), on ``x``'s device. One gather for
    the whole batch (no per-image loop: on a GPU that loop was hundreds of kernel launches a step).
    """
    b, _, h, w = x.shape
    padded = F.pad(x, (pad, pad, pad, pad), mode="replicate")
    rows = (offsets[0][:, None] + torch.arange(h, device=x.device)[None])[:, :, None]  # (B, h, 1)
    cols = (offsets[1][:, None] + torch.arange(w, device=x.device)[None])[:, None, :]  # (B, 1, w)
    batch = torch.arange(b, device=x.device)[:, None, None]
    return padded[batch, :, rows, cols].permute(0, 3, 1, 2).contiguous()  # (B, h, w, C) -> (B, C, h, w)


def load_frame_table(root: str | Path, image_size: int, num_workers: int = 0) -> FrameTable:
    """Decode every frame of the LeRobotDataset at ``root`` (offline) into a :class:`FrameTable`."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise FileNotFoundError(f"{root} is not a LeRobotDataset (no meta/info.json)")
    ds = LeRobotDataset(repo_id=f"local/{root.name}", root=root)
    features = dict(ds.meta.features)
    cams = sorted(k for k, f in features.items() if k.startswith("observation.images.") and f["dtype"] in ("image", "video"))
    if not cams:
        raise ValueError(f"dataset {root} has no observation.images.* features")
    for key in ("observation.state", "action"):
        if key not in features:
            raise ValueError(f"dataset {root} has no {key!r} feature (has {sorted(features)})")
    if tuple(features["action"]["shape"]) != (7,):
        raise ValueError(f"dataset action must be 7-D (DESIGN.md §6), got {features['action']['shape']}")
    n = len(ds)
    images = {k: torch.empty((n, 3, image_size, image_size), dtype=torch.uint8) for k in cams}
    state = torch.empty((n, int(features["observation.state"]["shape"][0])))
    action = torch.empty((n, 7))
    episode = torch.empty(n, dtype=torch.long)
    task_names: dict[str, int] = {}
    task_index = torch.empty(n, dtype=torch.long)
    loader = torch.utils.data.DataLoader(ds, batch_size=64, shuffle=False, num_workers=num_workers)
    i = 0
    for batch in loader:
        b = batch["action"].shape[0]
        for k in cams:
            x = batch[k].float()
            if x.shape[-2:] != (image_size, image_size):
                x = F.interpolate(x, size=(image_size, image_size), mode="bilinear", align_corners=False, antialias=True)
            images[k][i:i + b] = (x.clamp(0, 1) * 255).round().to(torch.uint8)
        state[i:i + b] = batch["observation.state"].float()
        action[i:i + b] = batch["action"].float()
        episode[i:i + b] = batch["episode_index"].long()
        for j, t in enumerate(batch["task"]):
            task_index[i + j] = task_names.setdefault(t, len(task_names))
        i += b
    if i != n:
        raise RuntimeError(f"read {i} frames from a dataset of {n}")
    if (episode[1:] < episode[:-1]).any():
        raise ValueError("dataset frames are not ordered by episode")
    episode_end = torch.empty(n, dtype=torch.long)
    change = torch.nonzero(episode[1:] != episode[:-1]).flatten() + 1
    bounds = torch.cat([torch.tensor([0]), change, torch.tensor([n])])
    for s, e in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
        episode_end[s:e] = e
    stats = {k: {s: torch.as_tensor(v, dtype=torch.float32) for s, v in ds.meta.stats[k].items()}
             for k in ("observation.state", "action")}
    return FrameTable(images=images, state=state, action=action, episode_end=episode_end,
                      task_index=task_index, tasks=sorted(task_names, key=task_names.get), stats=stats,
                      features=features, source_hash=dataset_hash(root), num_episodes=len(bounds) - 1)
