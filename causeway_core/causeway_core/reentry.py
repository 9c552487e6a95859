"""What Causeway knows about each task from its demonstrations: T* and S_B(g), saved together.

For every task of the library, the demonstrations of that task give (Sec. III-B, IV-A):

* its re-entry targets T* per gripper phase (:func:`causeway_core.targets.extract_task_targets`);
* its entry basin S_B(g), the tolerance expansion of the demonstrated set M_B
  (:class:`causeway_core.state.EntryBasin`).

Both are computed once, offline, from the same demonstrations a policy was trained or fine-tuned
on, and shipped next to the checkpoint as ``reentry/targets.yaml`` + ``reentry/demonstrated_sets.npz``,
so the robot needs neither the dataset nor the network at run time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from causeway_core.config import BasinConfig, ScheduleConfig
from causeway_core.state import DemonstratedSet, Demonstration, EntryBasin
from causeway_core.targets import TaskTargets, extract_task_targets
from causeway_core.tasks import TaskLibrary

TARGETS_FILE = "targets.yaml"
SETS_FILE = "demonstrated_sets.npz"


@dataclass(frozen=True)
class TaskReentry:
    """T* (per phase) and S_B(g) of one task."""

    targets: TaskTargets
    basin: EntryBasin


class ReentryLibrary(Mapping[str, TaskReentry]):
    """Task name → :class:`TaskReentry`, for the tasks that have demonstrations."""

    def __init__(self, entries: Mapping[str, TaskReentry]):
        self._entries = dict(entries)

    def __getitem__(self, name: str) -> TaskReentry:
        return self._entries[name]

    def __iter__(self):
        return iter(self._entries)

    def __len__(self) -> int:
        return len(self._entries)

    @property
    def basins(self) -> dict[str, EntryBasin]:
        return {name: e.basin for name, e in self._entries.items()}

    @classmethod
    def from_demonstrations(
        cls,
        demos: Sequence[Demonstration],
        library: TaskLibrary,
        basin_config: BasinConfig,
        schedule_config: ScheduleConfig,
    ) -> "ReentryLibrary":
        by_task: dict[str, list[Demonstration]] = {}
        for d in demos:
            if d.task not in library:
                raise ValueError(f"demonstration of unknown task {d.task!r}")
            by_task.setdefault(d.task, []).append(d)
        entries = {}
        for name, task_demos in by_task.items():
            task = library[name]
            entries[name] = TaskReentry(
                targets=extract_task_targets(task_demos, task, basin_config, schedule_config.target_rule),
                basin=EntryBasin.from_demonstrations(task_demos, task, basin_config),
            )
        return cls(entries)

    # ------------------------------------------------------------------ persistence

    def save(self, folder: str | Path) -> Path:
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        (folder / TARGETS_FILE).write_text(
            yaml.safe_dump({n: e.targets.to_dict() for n, e in self._entries.items()}, sort_keys=True)
        )
        arrays: dict[str, np.ndarray] = {}
        for name, e in self._entries.items():
            for phase, s in e.basin.sets.items():
                key = f"{name}/{phase}"
                arrays[f"{key}/relative_position"] = s.relative_position
                arrays[f"{key}/rotation"] = s.rotation
                arrays[f"{key}/gripper_labels"] = np.array(s.gripper_labels)
                arrays[f"{key}/source"] = s.source
                arrays[f"{key}/reference"] = np.array(s.reference)
        np.savez_compressed(folder / SETS_FILE, **arrays)
        return folder

    @classmethod
    def load(cls, folder: str | Path, library: TaskLibrary, basin_config: BasinConfig) -> "ReentryLibrary":
        folder = Path(folder)
        for f in (TARGETS_FILE, SETS_FILE):
            if not (folder / f).is_file():
                raise FileNotFoundError(f"re-entry data incomplete: no {folder / f}")
        targets_data = yaml.safe_load((folder / TARGETS_FILE).read_text()) or {}
        arrays = np.load(folder / SETS_FILE, allow_pickle=False)
        entries = {}
        for name, tdict in targets_data.items():
            if name not in library:
                raise ValueError(f"{folder / TARGETS_FILE}: task {name!r} is not in the task library")
            sets = {}
            for key in arrays.files:
                task_name, phase, field_name = key.split("/")
                if task_name != name or field_name != "reference":
                    continue
                base = f"{name}/{phase}"
                sets[phase] = DemonstratedSet(
                    task=name,
                    phase=phase,
                    reference=str(arrays[f"{base}/reference"]),
                    relative_position=arrays[f"{base}/relative_position"],
                    rotation=arrays[f"{base}/rotation"],
                    gripper_labels=tuple(str(x) for x in arrays[f"{base}/gripper_labels"]),
                    source=arrays[f"{base}/source"],
                )
            entries[name] = TaskReentry(
                targets=TaskTargets.from_dict(tdict),
                basin=EntryBasin(library[name], sets, basin_config.tolerances),
            )
        return cls(entries)
