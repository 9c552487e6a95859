"""What the bag says about the policy node's timing (for :mod:`.redecode`): its control ticks,
the chunks it swapped in (from /causeway/status), and when it took each instruction. Times are
log times in s (the recorder's clock; sim time under use_sim_time)."""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

TICK_EARLY_S = 0.02  # how far before its grid time a tick can be logged (grid phase estimate jitter)


def tick_times(arm_times: list[float], t_first: float, t_last: float, dt: float) -> list[tuple[float, bool]]:
    """(time, recorded) of every control tick: the recorded arm message times, and a grid of
    period dt where the node sent nothing.

    The node's timer fires on a fixed grid; a tick's command is logged at or after its grid time,
    late by the tick's own delay plus the recorder's (tens of ms on a loaded CPU), never early. So
    the grid is phase-locked to the on-time ticks (the earliest decile of the recorded phases
    about their circular mean) and a recorded tick takes the slot at or before it, allowing
    ``TICK_EARLY_S`` of jitter the other way: a command logged 60 ms late is its own slot's, not
    a sign that the slot before it was silent."""
    r = np.asarray(arm_times, dtype=float)
    angle = 2 * np.pi * ((r - r[0]) % dt) / dt
    mean = r[0] + (np.angle(np.exp(1j * angle).mean()) % (2 * np.pi)) / (2 * np.pi) * dt
    offset = (r - mean + dt / 2) % dt - dt / 2  # each tick's phase about the mean, in [-dt/2, dt/2)
    phase = mean + float(np.quantile(offset, 0.1))
    taken = set(np.floor((r - phase + TICK_EARLY_S) / dt).astype(int).tolist())
    k0, k1 = int(math.ceil((t_first - phase) / dt)), int(math.floor((t_last - phase) / dt))
    return sorted([(float(t), True) for t in r] + [(phase + k * dt, False) for k in range(k0, k1 + 1) if k not in taken])


@dataclass
class Swap:
    """A chunk the node swapped in: ``t`` the first status with its chunk_index; ``start`` when its
    decode began (t − decode_latency); ``obs_stamp`` the node's stamp of its observation (first
    command − observation_to_command), None when no status reported it; ``status`` its status."""

    t: float
    start: float
    obs_stamp: float | None
    status: Any
    stamp_candidates: tuple[float, ...] = ()  # obs_stamp if the first command shared the swap's /clock step

    def stamp_for(self, t_plan: float) -> float | None:
        """The candidate stamp a decode begun at t_plan can have seen (the latest not after it)."""
        if self.stamp_candidates:
            fit = [c for c in self.stamp_candidates if c <= t_plan + 1e-9]
            self.obs_stamp = max(fit) if fit else min(self.stamp_candidates)
        return self.obs_stamp


def chunk_swaps(status: list[tuple[float, Any]], arm_times: list[float], gripper_times: list[float]) -> list[Swap]:
    """The chunks of the recorded status. The node reads its cursor before its chunk count, so a
    periodic status racing a swap can carry the new index with the old chunk's latency: latency
    and mode come from the last status of each index, which never races."""
    by_index: dict[int, list[tuple[float, Any]]] = {}
    first_index = int(status[0][1].chunk_index) if status else 0
    for t, msg in status:
        if int(msg.chunk_index) > first_index:
            by_index.setdefault(int(msg.chunk_index), []).append((t, msg))
    swaps = []
    for index in sorted(by_index):
        items = by_index[index]
        t_swap, latency = items[0][0], max(0.0, float(items[-1][1].decode_latency))
        own = next(m for _, m in items if abs(float(m.decode_latency) - latency) < 1e-9)
        # The node takes observation_to_command right after the first command's gripper message:
        # the first command after the swap, or (sim time) the one logged on the swap's own step.
        stamps = []
        for k in dict.fromkeys((bisect.bisect_left(arm_times, t_swap), bisect.bisect_right(arm_times, t_swap))):
            g = bisect.bisect_left(gripper_times, arm_times[k]) if k < len(arm_times) else len(gripper_times)
            first = gripper_times[g] if g < len(gripper_times) else None
            o2c = [float(m.observation_to_command) for t, m in items
                   if first is not None and t > first and m.observation_to_command > 0]
            if o2c:
                stamps.append(first - o2c[0])
        swaps.append(Swap(t_swap, t_swap - latency, stamps[-1] if stamps else None, own, tuple(stamps)))
    return swaps


def instructions_taken(status: list[tuple[float, Any]], messages: list[tuple[float, str]]) -> tuple[list[tuple[float, str]], set[float]]:
    """(time the node took it, text) of every instruction, and the times of those known from the
    status only. A /causeway/instruction message counts
    from the node's first status showing it (its echo); an instruction the status shows but the
    bag has no message of (the node's initial_instruction, or a publisher the recorder had not
    matched yet) from that status (its text cut to the status' 256 characters)."""
    status_t = [t for t, _ in status]
    events, echoes = [], set()
    for (t, text), echo in zip(messages, echo_indices(status, messages)):
        events.append((t if echo is None else status_t[echo], text))
        echoes.add(echo)
    previous, from_status = "", set()
    for k, (t, msg) in enumerate(status):
        text = msg.instruction
        if text and text != previous and k not in echoes and "rejected" not in msg.message:
            events.append((t, text))
            from_status.add(t)
        if "rejected" not in msg.message:  # a rejected instruction's echo: the old one stays
            previous = text
    return sorted(events), from_status


def echo_indices(status: list[tuple[float, Any]], messages: list[tuple[float, str]]) -> list[int | None]:
    """For each /causeway/instruction message, the index of the node's echo in ``status``: the
    first status at or after it showing its text (None if none does)."""
    status_t = [t for t, _ in status]
    return [next((k for k in range(bisect.bisect_left(status_t, t), len(status))
                  if status[k][1].instruction == text[:256]), None) for t, text in messages]


def missed_echoes(status: list[tuple[float, Any]], messages: list[tuple[float, str]], motion_times: list[float],
                  lag_s: float) -> list[tuple[float, str, int]]:
    """(time, text, commands) of each instruction message whose echo the bag lacks: the node
    publishes the echo in the instruction's own callback, before it can decode a chunk for it, so
    motion commands logged more than ``lag_s`` (the recorder's lag) after the message and before
    the first status showing its text mean that status is a later one, not the echo."""
    out = []
    for (t, text), echo in zip(messages, echo_indices(status, messages)):
        if echo is None:
            continue
        n = bisect.bisect_left(motion_times, status[echo][0]) - bisect.bisect_right(motion_times, t + lag_s)
        if n > 0:
            out.append((t, text, n))
    return out


def nearest(times: list[float], t: float, within: float) -> int | None:
    i = bisect.bisect_left(times, t)
    best = min((j for j in (i - 1, i) if 0 <= j < len(times)), key=lambda j: abs(times[j] - t), default=None)
    return best if best is not None and abs(times[best] - t) <= within else None
