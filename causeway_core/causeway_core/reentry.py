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

from causeway_core.config import BasinConfig, BasinTolerances, Neighbourhood, ScheduleConfig, TargetRuleConfig
from causeway_core.state import DemonstratedSet, Demonstration, EntryBasin, GripperState, object_centric_state
from causeway_core.targets import TargetRuleError, TaskTargets, target_from_set
from causeway_core.tasks import TaskLibrary

TARGETS_FILE = "targets.yaml"
SETS_FILE = "demonstrated_sets.npz"
TOLERANCES_FILE = "tolerances.yaml"
_BANDS = ("position_m", "approach_axis_deg", "roll_positive_rad", "roll_negative_rad")


def save_tolerances(folder: str | Path, measured: Mapping) -> Path:
    """Write a head's measured S_B(g) tolerances (:func:`causeway_core.eval.tolerances.measured_tolerances`)."""
    path = Path(folder) / TOLERANCES_FILE
    tolerances_from(measured)  # valid bands only
    path.write_text(yaml.safe_dump(dict(measured), sort_keys=False))
    return path


def tolerances_from(measured: Mapping) -> tuple[BasinTolerances, Neighbourhood]:
    """(S_B(g) tolerances, handoff neighbourhood) of measured bands: the neighbourhood takes the
    position and approach bands (Sec. IV-A: a local neighbourhood of T* inside S_B(g))."""
    missing = [k for k in _BANDS if k not in measured]
    if missing:
        raise ValueError(f"measured tolerances lack {missing}")
    basin = BasinTolerances(**{k: float(measured[k]) for k in _BANDS})
    return basin, Neighbourhood(position_m=basin.position_m, approach_axis_deg=basin.approach_axis_deg)


def load_tolerances(folder: str | Path) -> tuple[BasinTolerances, Neighbourhood] | None:
    """The bundle's measured tolerances, or None (basin.yaml's / schedule.yaml's defaults apply)."""
    path = Path(folder) / TOLERANCES_FILE
    if not path.is_file():
        return None
    try:
        return tolerances_from(yaml.safe_load(path.read_text()) or {})
    except (ValueError, TypeError) as e:
        raise ValueError(f"{path}: {e}") from e


@dataclass(frozen=True)
class TaskReentry:
    """T* (per phase) and S_B(g) of one task."""

    targets: TaskTargets
    basin: EntryBasin


def gripper_state_of(label: str) -> GripperState:
    """A GripperState with the discrete label ``label`` (:func:`causeway_core.state.gripper_label`)."""
    if label == "open":
        return GripperState(0.0, 0.0, is_open=True, holding=False)
    if label == "closed_empty":
        return GripperState(1.0, 1.0, is_open=False, holding=False)
    if label.startswith("holding:"):
        held = label.split(":", 1)[1]
        return GripperState(0.6, 1.0, is_open=False, holding=True, held_object=None if held == "?" else held)
    raise ValueError(f"unknown gripper label {label!r}")


def target_outside_basin(entry: TaskReentry) -> list[str]:
    """The phases whose T* (with its own gripper state) is outside the task's S_B(g), with the
    failing components; empty when every T* is inside (Sec. IV-A: T* is chosen from S_B(g))."""
    problems = []
    task = entry.basin.task
    for phase, t in entry.targets.targets.items():
        xi = object_centric_state(task, t.offset, t.rotation, gripper_state_of(t.gripper_label),
                                  {t.reference: np.zeros(3)})
        check = entry.basin.contains(xi)
        if not check.inside or check.phase != phase:
            problems.append(f"{phase} phase: failing {list(check.failing) or [check.phase + ' branch']}")
    return problems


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
        basins = {name: EntryBasin.from_demonstrations(task_demos, library[name], basin_config)
                  for name, task_demos in by_task.items()}
        return cls.from_basins(basins, schedule_config.target_rule)

    @classmethod
    def from_basins(cls, basins: Mapping[str, EntryBasin], rule: TargetRuleConfig) -> "ReentryLibrary":
        """T* of every task and phase by the fixed rule, from each task's demonstrated sets M_B
        (:func:`causeway_core.targets.target_from_set`), each checked to lie inside S_B(g)."""
        entries = {}
        for name, basin in basins.items():
            targets = TaskTargets(name, {ph: target_from_set(s, basin.task, basin.tolerances, rule)
                                         for ph, s in basin.sets.items()})
            entry = TaskReentry(targets=targets, basin=basin)
            outside = target_outside_basin(entry)
            if outside:
                raise TargetRuleError(f"task {name!r}: T* lies outside S_B(g) — " + "; ".join(outside))
            entries[name] = entry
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

    @staticmethod
    def load_basins(folder: str | Path, library: TaskLibrary, basin_config: BasinConfig) -> dict[str, EntryBasin]:
        """The entry basins S_B(g) (their demonstrated sets M_B) of ``folder/demonstrated_sets.npz``."""
        folder = Path(folder)
        if not (folder / SETS_FILE).is_file():
            raise FileNotFoundError(f"re-entry data incomplete: no {folder / SETS_FILE}")
        arrays = np.load(folder / SETS_FILE, allow_pickle=False)
        sets: dict[str, dict[str, DemonstratedSet]] = {}
        for key in arrays.files:
            name, phase, field_name = key.split("/")
            if field_name != "reference":
                continue
            if name not in library:
                raise ValueError(f"{folder / SETS_FILE}: task {name!r} is not in the task library")
            base = f"{name}/{phase}"
            sets.setdefault(name, {})[phase] = DemonstratedSet(
                task=name,
                phase=phase,
                reference=str(arrays[f"{base}/reference"]),
                relative_position=arrays[f"{base}/relative_position"],
                rotation=arrays[f"{base}/rotation"],
                gripper_labels=tuple(str(x) for x in arrays[f"{base}/gripper_labels"]),
                source=arrays[f"{base}/source"],
            )
        return {name: EntryBasin(library[name], s, basin_config.tolerances) for name, s in sets.items()}

    @classmethod
    def load(cls, folder: str | Path, library: TaskLibrary, basin_config: BasinConfig) -> "ReentryLibrary":
        folder = Path(folder)
        if not (folder / TARGETS_FILE).is_file():
            raise FileNotFoundError(f"re-entry data incomplete: no {folder / TARGETS_FILE}")
        targets_data = yaml.safe_load((folder / TARGETS_FILE).read_text()) or {}
        basins = cls.load_basins(folder, library, basin_config)
        entries = {}
        for name, tdict in targets_data.items():
            if name not in library:
                raise ValueError(f"{folder / TARGETS_FILE}: task {name!r} is not in the task library")
            if name not in basins:
                raise ValueError(f"{folder / SETS_FILE}: no demonstrated sets of task {name!r}")
            entries[name] = TaskReentry(targets=TaskTargets.from_dict(tdict), basin=basins[name])
        return cls(entries)
