"""The task library: instructions ℓ and the objects they refer to (paper Sec. III-A, Eq. 2).

Each :class:`TaskSpec` names the manipulated object o_B and, for pick-and-place tasks, the
destination d_B — the two task references r_B of Eq. 2. The library is loaded from
``hardware_config/config/tasks.yaml``. :meth:`TaskLibrary.match` maps an operator's instruction
text to a task: exact match first, then a normalised match (case, whitespace, punctuation and a
leading "please" ignored); unknown text gives ``None`` (the schedule then stays inactive).
"""

from __future__ import annotations

import re
import string
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

__all__ = ["MAX_INSTRUCTION_CHARS", "TaskLibrary", "TaskSpec", "load_task_library", "normalise_instruction"]

#: Longest instruction text accepted by :meth:`TaskLibrary.match`.
MAX_INSTRUCTION_CHARS = 512

_PUNCT = re.compile("[" + re.escape(string.punctuation) + "]")
_SPACE = re.compile(r"\s+")


def normalise_instruction(text: str) -> str:
    """Lower-case, punctuation → space, whitespace collapsed, a leading "please" dropped."""
    t = _PUNCT.sub(" ", text.lower())
    t = _SPACE.sub(" ", t).strip()
    if t == "please":
        return ""
    if t.startswith("please "):
        t = t[len("please ") :]
    return t


@dataclass(frozen=True)
class TaskSpec:
    """One task B: its name, canonical instruction ℓ_B, o_B, d_B (None when there is no place
    step, e.g. pressing a button) and alternative phrasings."""

    name: str
    instruction: str
    manipulated_object: str
    destination: str | None = None
    aliases: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        for key in ("name", "instruction", "manipulated_object"):
            value = getattr(self, key)
            if not isinstance(value, str) or not value.strip():
                raise ValueError(f"task {self.name!r}: {key} must be a non-empty string, got {value!r}")
        if self.destination is not None and (not isinstance(self.destination, str) or not self.destination.strip()):
            raise ValueError(f"task {self.name!r}: destination must be a non-empty string or null")
        if self.destination == self.manipulated_object:
            raise ValueError(f"task {self.name!r}: destination equals manipulated_object")
        if not isinstance(self.aliases, tuple) or not all(isinstance(a, str) and a.strip() for a in self.aliases):
            raise ValueError(f"task {self.name!r}: aliases must be a tuple of non-empty strings")

    @property
    def has_grasp(self) -> bool:
        """Pick-and-place task (o_B is grasped and carried to d_B)."""
        return self.destination is not None

    def phrasings(self) -> tuple[str, ...]:
        return (self.instruction, *self.aliases)


class TaskLibrary(Mapping[str, TaskSpec]):
    """Tasks by name, with instruction matching. Read-only mapping ``name -> TaskSpec``."""

    def __init__(self, tasks: list[TaskSpec] | tuple[TaskSpec, ...]):
        self._tasks: dict[str, TaskSpec] = {}
        self._exact: dict[str, str] = {}
        self._normalised: dict[str, str] = {}
        for task in tasks:
            if not isinstance(task, TaskSpec):
                raise TypeError(f"TaskLibrary takes TaskSpec items, got {type(task).__name__}")
            if task.name in self._tasks:
                raise ValueError(f"duplicate task name {task.name!r}")
            self._tasks[task.name] = task
            for phrase in task.phrasings():
                norm = normalise_instruction(phrase)
                if not norm:
                    raise ValueError(f"task {task.name!r}: phrasing {phrase!r} is empty after normalisation")
                other = self._normalised.get(norm)
                if other is not None and other != task.name:
                    raise ValueError(
                        f"phrasing {phrase!r} of task {task.name!r} collides with task {other!r}"
                    )
                self._exact[phrase] = task.name
                self._normalised[norm] = task.name
        if not self._tasks:
            raise ValueError("a task library needs at least one task")

    def __getitem__(self, name: str) -> TaskSpec:
        try:
            return self._tasks[name]
        except KeyError:
            raise KeyError(f"no task {name!r}; known: {sorted(self._tasks)}") from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._tasks)

    def __len__(self) -> int:
        return len(self._tasks)

    @property
    def objects(self) -> frozenset[str]:
        """Every object name any task refers to (o_B and d_B)."""
        names = set()
        for t in self._tasks.values():
            names.add(t.manipulated_object)
            if t.destination is not None:
                names.add(t.destination)
        return frozenset(names)

    def match(self, text: str) -> TaskSpec | None:
        """The task whose instruction or alias is ``text``: exact, then normalised; else None.

        Raises ``TypeError`` for non-strings and ``ValueError`` for text over
        :data:`MAX_INSTRUCTION_CHARS` characters.
        """
        if not isinstance(text, str):
            raise TypeError(f"instruction must be a string, got {type(text).__name__}")
        if len(text) > MAX_INSTRUCTION_CHARS:
            raise ValueError(
                f"instruction is {len(text)} characters long; at most {MAX_INSTRUCTION_CHARS} accepted"
            )
        name = self._exact.get(text)
        if name is None:
            name = self._normalised.get(normalise_instruction(text))
        return None if name is None else self._tasks[name]

    @classmethod
    def from_mapping(cls, data: Any, where: str = "tasks.yaml") -> "TaskLibrary":
        """Build from ``{"tasks": [{name, instruction, manipulated_object, destination, aliases}]}``."""
        if not isinstance(data, dict) or set(data) != {"tasks"}:
            raise ValueError(f"{where}: top level must be a mapping with the single key 'tasks'")
        items = data["tasks"]
        if not isinstance(items, list):
            raise ValueError(f"{where}: tasks must be a list")
        allowed = {"name", "instruction", "manipulated_object", "destination", "aliases"}
        tasks = []
        for i, item in enumerate(items):
            if not isinstance(item, dict):
                raise ValueError(f"{where}: tasks[{i}] must be a mapping")
            unknown = sorted(set(item) - allowed)
            if unknown:
                raise ValueError(f"{where}: tasks[{i}]: unknown key(s) {unknown}; allowed: {sorted(allowed)}")
            for key in ("name", "instruction", "manipulated_object"):
                if key not in item:
                    raise ValueError(f"{where}: tasks[{i}].{key} is missing")
            aliases = item.get("aliases") or []
            if not isinstance(aliases, list):
                raise ValueError(f"{where}: tasks[{i}].aliases must be a list")
            try:
                tasks.append(
                    TaskSpec(
                        name=item["name"],
                        instruction=item["instruction"],
                        manipulated_object=item["manipulated_object"],
                        destination=item.get("destination"),
                        aliases=tuple(aliases),
                    )
                )
            except ValueError as exc:
                raise ValueError(f"{where}: tasks[{i}]: {exc}") from None
        try:
            return cls(tasks)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None


def load_task_library(path: str | Path | None = None) -> TaskLibrary:
    """The task library in ``hardware_config/config/tasks.yaml`` (or ``path``)."""
    import yaml

    if path is None:
        from causeway_core.paths import config_file

        path = config_file("tasks.yaml")
    path = Path(path)
    with open(path, encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    return TaskLibrary.from_mapping(data, path.name)
