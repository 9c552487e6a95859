"""The divergence report of ``causeway replay BAG --policy CKPT``: recorded commands
against the commands re-decoded offline, tick by tick (see :mod:`.redecode`).

Per control tick where either side sent a motion command: joint-space error = max over the six
joints of |q_recorded − q_redecoded| [rad] (``link_base`` joint angles), gripper error =
|closure_recorded − closure_redecoded| (0 open … 1 closed). A tick where only one side commanded
(the other held, or sent nothing) counts as diverging without bound.

A command *diverges* when its joint error exceeds ``tolerance_rad`` or only one side sent it;
the check fails when more than ``ALLOWED_SHARE`` of the commands diverge, or more than that share
of the matched ones differ in gripper closure by more than ``gripper_tolerance``. A share, not
"none": on a moving robot under CPU load the node now and then computes a command from a joint
state several samples old, or decodes from inputs older than the ones it stamped (its executor
and inference thread starve each other), which the bag cannot attribute: measured 0 to 14 of
~400 commands (≤ 3.4 %) of sim runs on a loaded 2-core machine, the most with decodes of up to
1.3 s. A change of checkpoint, gains, noise seed or method moved 231 to 404 of them by more than
1 mrad (docs/results/replay_divergence.md). A change confined to fewer commands than the share
still shows in ``diverging`` and the maximum.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

# Defaults of --tolerance / --gripper-tolerance. The same checkpoint and code re-decoded recorded
# commands to 0 rad at the median and ≤ 0.72 mrad at the maximum (a trained flow head, write
# engaged), but for the starved ticks above; 1 mrad is ~0.4 mm at the TCP of a 0.4 m arm.
DEFAULT_TOLERANCE_RAD = 1e-3
DEFAULT_GRIPPER_TOLERANCE = 1e-3
ALLOWED_SHARE = 0.05


def error_stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values, dtype=float)
    return {"max": float(a.max()), "median": float(np.median(a)), "p95": float(np.percentile(a, 95)),
            "p99": float(np.percentile(a, 99))}


@dataclass
class TickComparison:
    """Counts over the control ticks, and the errors of the ticks where both sides commanded."""

    commands: dict[str, int] = field(default_factory=lambda: dict(
        recorded=0, redecoded=0, matched=0, recorded_only=0, redecoded_only=0, recorded_holds=0, redecoded_holds=0))
    joint_errors: list[float] = field(default_factory=list)
    gripper_errors: list[float] = field(default_factory=list)

    def add(self, recorded, redecoded, gripper_recorded: float | None) -> None:
        """recorded: q (6,) of a motion command, None for a hold, "none" if nothing was sent;
        redecoded: ("cmd", q, closure), ("hold", cause) or None."""
        c = self.commands
        rec_cmd = isinstance(recorded, np.ndarray)
        new_cmd = redecoded is not None and redecoded[0] == "cmd"
        c["recorded"] += rec_cmd
        c["recorded_holds"] += recorded is None
        c["redecoded"] += new_cmd
        c["redecoded_holds"] += redecoded is not None and redecoded[0] == "hold"
        if rec_cmd and new_cmd:
            c["matched"] += 1
            self.joint_errors.append(float(np.max(np.abs(recorded - redecoded[1]))))
            if gripper_recorded is not None:
                self.gripper_errors.append(abs(gripper_recorded - redecoded[2]))
        elif rec_cmd:
            c["recorded_only"] += 1
        elif new_cmd:
            c["redecoded_only"] += 1

    def all_ticks_errors(self) -> list[float]:
        unmatched = self.commands["recorded_only"] + self.commands["redecoded_only"]
        return self.joint_errors + [math.inf] * unmatched


@dataclass
class DivergenceReport:
    bag: str
    policy: str
    recorded_policy: str
    same_checkpoint: bool | None  # the bundle's SHA-256 equals the recorded one (None: not recorded)
    parameters: dict[str, Any]
    chunk_timing: str  # "status" (the recorded swaps) or "modelled"
    topic_counts: dict[str, int]
    commands: dict[str, int]
    joint_error_rad: dict[str, float] | None  # over matched ticks
    gripper_error: dict[str, float] | None
    diverging: int  # commands with joint error > tolerance, or sent by one side only
    gripper_diverging: int  # matched commands with gripper error > gripper_tolerance
    chunks: dict[str, Any]
    tolerance_rad: float
    gripper_tolerance: float
    failures: list[str] = field(default_factory=list)
    input_gaps: int = 0  # snapshots the node found fresh (it commanded or decoded) that look stale in the bag

    @classmethod
    def build(cls, ticks: TickComparison, tolerance_rad: float, gripper_tolerance: float, **fields) -> "DivergenceReport":
        all_errors = ticks.all_ticks_errors()
        report = cls(commands=ticks.commands, joint_error_rad=error_stats(ticks.joint_errors),
                     gripper_error=error_stats(ticks.gripper_errors),
                     diverging=sum(e > tolerance_rad for e in all_errors),
                     gripper_diverging=sum(e > gripper_tolerance for e in ticks.gripper_errors),
                     tolerance_rad=tolerance_rad, gripper_tolerance=gripper_tolerance, **fields)
        if ticks.commands["matched"] == 0:
            report.failures.append("no recorded motion command has a re-decoded one at its tick")
        elif report.diverging > ALLOWED_SHARE * len(all_errors):
            report.failures.append(f"{report.diverging} of {len(all_errors)} commands diverge by more than "
                                   f"{tolerance_rad:g} rad (allowed {ALLOWED_SHARE:.0%})")
        if report.gripper_diverging > ALLOWED_SHARE * len(ticks.gripper_errors):
            report.failures.append(f"{report.gripper_diverging} of {len(ticks.gripper_errors)} gripper commands "
                                   f"differ by more than {gripper_tolerance:g} (allowed {ALLOWED_SHARE:.0%})")
        if report.failures and report.input_gaps:
            report.failures.append(f"at {report.input_gaps} ticks or decodes the node found its inputs fresh, the "
                                   "bag's newest are older than the staleness limit (the recorder lagged or dropped "
                                   "best-effort sensor messages: an overloaded machine?), so the re-decode may have "
                                   "used older inputs than the node and part of the divergence is the bag's")
        return report

    @property
    def passed(self) -> bool:
        return not self.failures

    def to_dict(self) -> dict[str, Any]:
        return {**asdict(self), "passed": self.passed}

    def summary(self) -> str:
        c, ch = self.commands, self.chunks
        same = {True: "the recorded one", False: "NOT the recorded one", None: "recorded one unknown"}[self.same_checkpoint]
        lines = [
            f"bag {self.bag}",
            f"policy {self.policy} ({same}; recorded: {self.recorded_policy or '-'})",
            "parameters: " + ", ".join(f"{k}={v}" for k, v in sorted(self.parameters.items())),
            "topics: " + ", ".join(f"{t}={n}" for t, n in sorted(self.topic_counts.items())),
            f"commands: recorded {c['recorded']}, re-decoded {c['redecoded']}, matched {c['matched']}, "
            f"only recorded {c['recorded_only']}, only re-decoded {c['redecoded_only']}; holds recorded "
            f"{c['recorded_holds']}, re-decoded {c['redecoded_holds']}",
        ]
        for name, st, unit in (("joint error", self.joint_error_rad, " rad"), ("gripper error", self.gripper_error, "")):
            lines.append(f"{name}: " + ("-" if st is None else ", ".join(
                f"{k} {st[k]:.3g}{unit}" for k in ("max", "median", "p95", "p99"))))
        lines.append(f"diverging commands: {self.diverging} (> {self.tolerance_rad:g} rad, or sent by one side only); "
                     f"gripper {self.gripper_diverging} (> {self.gripper_tolerance:g})")
        agree = (f"; phase agrees {ch['phase_agree']}/{ch['compared']}, mode (bare/causeway) "
                 f"{ch['mode_agree']}/{ch['mode_compared']}" if ch.get("compared") else "")
        lines.append(f"chunks ({self.chunk_timing} timing): recorded {ch['recorded'] if ch['recorded'] is not None else '-'}, "
                     f"re-decoded {ch['redecoded']}, plan errors {ch['plan_errors']}{agree}")
        verdict = "PASS" if self.passed else "FAIL: " + "; ".join(self.failures)
        lines.append(f"{verdict} (tolerance {self.tolerance_rad:g} rad, gripper {self.gripper_tolerance:g}, "
                     f"at most {ALLOWED_SHARE:.0%} of the commands beyond)")
        return "\n".join(lines)
