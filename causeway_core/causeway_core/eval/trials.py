"""Trials: seeded deterministic units of the evaluation, and the append-only results file.

Paper Sec. V-A: one switch trial = (policy, method, ordered pair A→B, switch timing τ, initial
state k, rollout r); one from-scratch trial = (policy, task B, k, r), a sample of ρ_B (Sec. III-A,
the reference of Eq. 1). Its outcome depends only on the spec (MuJoCo is deterministic, the torch
RNG is seeded from the spec, torch runs single-threaded), so a trial may run in any process on
any backend and give the same numbers.

Results are JSON Lines, one finished trial per line, appended (and flushed, fsync'd) as each
trial finishes; re-running the same sweep skips the trial ids already present with a result, so
a crashed sweep resumes where it stopped. A trial that raised is recorded with an ``error`` and
run again on the next run (the newer line wins, :meth:`ResultsFile.latest`). A torn last line
(crash mid-write) is ignored with a warning.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import warnings
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from causeway_core.eval.config import METHODS, TIMINGS

KINDS = ("switch", "scratch", "escape", "tolerance", "gate")
SCRATCH = "scratch"  # the timing field of a from-scratch trial (no switch happens)


@dataclass(frozen=True)
class TrialSpec:
    """One unit of work.

    kind      "switch" (Table I), "scratch" (ρ_B), "escape" (escape map), "tolerance" (basin
              sweep), "gate";
    policy    label of the policy (head) under test (results of several heads share a file);
    method    one of METHODS (switch trials); "bare" for from-scratch trials and the diagnostics;
    source    task A (None for scratch trials, and for tolerance trials, which start at a placed
              pose of ``target``);
    target    task B (switch, scratch), the probe instruction's task (escape), the task (tolerance);
    timing    "30" / "60" / "done" (switch); "scratch" (scratch); the probe step along A as a
              string (escape, gate);
    init_index, rollout   initial state k and rollout r (the sim seed);
    probe     extra parameters of a diagnostic (e.g. {"component": "roll", "offset": -0.15}).
    """

    kind: str
    policy: str
    method: str
    source: str | None
    target: str
    timing: str
    init_index: int
    rollout: int
    probe: tuple[tuple[str, Any], ...] = ()

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"trial kind must be one of {KINDS}, got {self.kind!r}")
        if self.method not in METHODS:
            raise ValueError(f"unknown method {self.method!r}; known: {list(METHODS)}")
        if self.kind == "switch" and self.timing not in TIMINGS:
            raise ValueError(f"switch timing must be one of {TIMINGS}, got {self.timing!r}")
        if self.kind == "switch" and (self.source is None or self.source == self.target):
            raise ValueError(f"a switch trial needs a source task different from the target, got {self.source!r}")
        if self.kind == "scratch" and (self.source is not None or self.method != "bare" or self.timing != SCRATCH):
            raise ValueError("a scratch trial has source None, method 'bare' and timing 'scratch', got "
                             f"source={self.source!r}, method={self.method!r}, timing={self.timing!r}")
        if int(self.init_index) < 0 or int(self.rollout) < 0:
            raise ValueError("init_index and rollout must be >= 0")
        object.__setattr__(self, "probe", tuple(sorted((str(k), v) for k, v in dict(self.probe).items())))

    @property
    def trial_id(self) -> str:
        """Stable id: a digest of every field (same spec ⇒ same id on every machine)."""
        payload = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(payload.encode()).hexdigest()[:20]

    @property
    def seed(self) -> int:
        """Torch/numpy seed of the trial, derived from the spec *without* the method, so every
        method sees the same policy noise stream for the same (pair, timing, state, rollout)."""
        d = self.to_dict()
        d.pop("method")
        payload = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return int(hashlib.sha256(payload.encode()).hexdigest()[:15], 16)

    def probe_dict(self) -> dict[str, Any]:
        return dict(self.probe)

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["probe"] = {k: v for k, v in self.probe}
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "TrialSpec":
        d = dict(d)
        d["probe"] = tuple(dict(d.get("probe") or {}).items())
        return cls(**d)


def task_pairs(tasks: Iterable[str]) -> list[tuple[str, str]]:
    """All ordered pairs (A, B), A ≠ B, in library order."""
    names = list(tasks)
    return [(a, b) for a in names for b in names if a != b]


def same_object(library, a: str, b: str) -> bool:
    """o_A = o_B (H4: reported separately; here plate ↔ shelf, both the bowl)."""
    return library[a].manipulated_object == library[b].manipulated_object


def switch_trials(policy: str, methods: Iterable[str], pairs: Iterable[tuple[str, str]],
                  timings: Iterable[str], n_initial_states: int, rollouts: int) -> list[TrialSpec]:
    """The Table I sweep: methods × pairs × timings × initial states × rollouts.

    Ordered rollout-major, then initial state: every prefix of a long sweep (one stopped early, or
    still running) covers all pairs, timings and methods evenly rather than the first pairs only.
    """
    methods, pairs, timings = list(methods), list(pairs), list(timings)
    return [
        TrialSpec("switch", policy, m, a, b, t, k, r)
        for r in range(rollouts) for k in range(n_initial_states)
        for t in timings for (a, b) in pairs for m in methods
    ]


def scratch_trials(policy: str, tasks: Iterable[str], n_initial_states: int, rollouts: int) -> list[TrialSpec]:
    """ρ_B samples: ℓ_B (bare) from each initial state k × rollout r, per task (Sec. III-A)."""
    tasks = list(tasks)
    return [TrialSpec("scratch", policy, "bare", None, b, SCRATCH, k, r)
            for r in range(rollouts) for k in range(n_initial_states) for b in tasks]


def full_suite(policy: str, library, methods: Iterable[str], timings: Iterable[str], n_initial_states: int,
               rollouts: int) -> list[TrialSpec]:
    """Everything the issue-6 islands table and Table I need for one policy: the from-scratch
    trials of every task, then every ordered pair × timings × states × rollouts × methods."""
    return (scratch_trials(policy, library, n_initial_states, rollouts)
            + switch_trials(policy, methods, task_pairs(library), timings, n_initial_states, rollouts))


class ResultsFile:
    """Append-only JSON Lines of finished trials: {"trial_id", "spec", "result"} per line."""

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def records(self) -> Iterator[dict[str, Any]]:
        if not self.path.is_file():
            return
        torn = 0
        with open(self.path, encoding="utf-8") as fh:
            for n, line in enumerate(fh, 1):
                line = line.strip()
                if not line:
                    continue
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:
                    torn += 1
                    continue
                if not isinstance(rec, dict) or "trial_id" not in rec or "spec" not in rec:
                    raise ValueError(f"{self.path}:{n}: not a trial record")
                yield rec
        if torn:
            warnings.warn(f"{self.path}: ignored {torn} unparseable line(s) (torn write?)", stacklevel=2)

    def latest(self) -> list[dict[str, Any]]:
        """One record per trial id, in file order of first appearance: the last one without an
        ``error`` if any, else the last errored one (what the report counts)."""
        best: dict[str, dict[str, Any]] = {}
        for rec in self.records():
            old = best.get(rec["trial_id"])
            if old is None or "error" in old.get("result", {}) or "error" not in rec.get("result", {}):
                best[rec["trial_id"]] = rec
        return list(best.values())

    def finished_ids(self) -> set[str]:
        """Trial ids with a result (errored trials are not finished: they run again)."""
        return {r["trial_id"] for r in self.records() if "error" not in r.get("result", {})}

    def pending(self, specs: Iterable[TrialSpec]) -> list[TrialSpec]:
        """Specs not yet in the file (resume-skip), duplicates removed, order kept."""
        done = self.finished_ids()
        out, seen = [], set()
        for s in specs:
            tid = s.trial_id
            if tid not in done and tid not in seen:
                out.append(s)
                seen.add(tid)
        return out

    def append(self, spec: TrialSpec, result: dict[str, Any]) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        line = json.dumps({"trial_id": spec.trial_id, "spec": spec.to_dict(), "result": result},
                          sort_keys=True, allow_nan=True)
        with open(self.path, "a+b") as fh:
            fh.seek(0, os.SEEK_END)
            if fh.tell() > 0:
                fh.seek(-1, os.SEEK_END)
                if fh.read(1) != b"\n":  # a torn last line: start a fresh one
                    fh.write(b"\n")
            fh.write(line.encode() + b"\n")
            fh.flush()
            os.fsync(fh.fileno())
