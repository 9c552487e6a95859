"""The one closed-loop rollout of the harness (paper Sec. III-A, Eq. 1; Sec. V-A protocol, Table I).

Every closed-loop number (from-scratch success, the islands table, Table I, the diagnostics)
comes from :class:`Driver`, which runs the one controller the ROS node runs.

A from-scratch trial (a sample of ρ_B): reset the scene for B at initial state k with seed r;
run the bare policy under ℓ_B for up to ``target_horizon`` steps (the budget B gets after a
switch, so ρ_B and ρ_{A→B} compare like for like); success = B's predicate held at some step.

A switch trial (a sample of ρ_{A→B}(s_τ), s_τ ~ p_A^π): reset the scene for A at initial state k
with seed r; run the bare policy under ℓ_A (controller method "bare") until the switch — step 30,
step 60, or A's success predicate ("done"; at most ``source_horizon`` steps, else the switch
happens anyway and ``source_completed`` is false); then hand the robot to the method's
controller, issue ℓ_B (the current chunk is discarded: it re-plans at once), and run up to
``target_horizon`` steps or until B succeeds.

Protocol decisions (fixed for all pairs, heads and timings):
  * the button predicate latches "pressed since reset" in SimWorld; at the switch the latch is
    cleared, so B = button counts only a press after the switch (a press during A is not B's
    success); the other predicates are state predicates of the current step;
  * B's predicate is checked at the switch state too (success after 0 steps is possible for
    the state predicates).

Control loop per 10 Hz step (as the ROS node does): ``controller.observe(obs)``; every
``n_action_steps`` actions (and at once after the switch) ``controller.plan(obs)``; each action →
``controller.joint_target`` (IK from the measured joints) → the safety envelope of safety.yaml
(``SafetyEnvelope.check_target`` against the measured joints, the node's gate: a rejected command
becomes a hold at the measured joints with the gripper left at its last command, a too-fast one
is rate-limited) → ``SimWorld.step_joints``. One envelope runs through a trial (across the
switch: the arm's velocity carries over); a reference method that moves the arm by itself
(placement, the servo) leaves it at rest. Each trial records ``envelope_holds`` (cause → count)
and ``rate_limited``. Images are
rendered only on plan steps (the only place they are read), unless ``render.image_age_steps`` of
eval.yaml asks for images older than the joint state (:class:`CameraLag`).

Metrics (per trial): success of B; Reach = the hand entered the handoff neighbourhood of T*
(``targets.in_neighbourhood`` with the schedule's neighbourhood; the T* of the gripper phase:
closed-phase T* while the hand holds o_B, else open-phase) at some step after the switch (from
the start, for scratch trials) — computed the same way for every method; Fin∣R is aggregated in
the report.

Why two controllers: :meth:`CausewayController.instruct` treats every instruction as a switch,
so a "causeway" controller would arm the write for ℓ_A at step 0. The A phase therefore runs on a
bare controller; at the switch the method's controller receives the previous step's
observation and action through its public ``observe``/``joint_target`` (so its gripper-state
memory is the same), then ℓ_B.
"""

from __future__ import annotations

import time
from collections import Counter, deque
from typing import Any

import numpy as np

from causeway_core.eval.methods import (
    ServoReference,
    build_controller,
    object_positions,
    place_at_target,
)
from causeway_core.eval.handoff import handoff_state
from causeway_core.eval.trials import TrialSpec
from causeway_core.state import OPEN_PHASE


def seed_everything(seed: int) -> None:
    import torch

    torch.manual_seed(seed)
    np.random.seed(seed % (2**32))


def robot_observation(world_obs: dict, object_positions: dict | None = None):
    """The controller's observation of a world observation; ``object_positions`` in place of the
    sim's ground truth (eval.objects.TagObjects)."""
    from causeway_core.observation import RobotObservation

    q = np.asarray(world_obs["joint_positions"], dtype=float)
    return RobotObservation(
        joint_positions=q[:6],
        gripper_closure=float(world_obs["gripper"]),
        images=world_obs.get("images", {}),
        object_positions=(object_positions if object_positions is not None
                          else {n: p for n, (p, _q) in world_obs["objects"].items()}),
        stamp=float(world_obs["time"]),
    )


class CameraLag:
    """World observations whose images are ``age`` control steps older than the joint state.

    ``age`` 0: images rendered at the step that asks for them (what the harness has always done).
    ``age`` n > 0: every step is rendered and kept; a step that asks for images gets those of
    ``n`` steps before, or the oldest kept while fewer have passed since the history began. The
    history restarts when the world skipped a step it did not see (a reset, a reference method
    moving the arm), so an image is never older than ``n``."""

    def __init__(self, world, age: int):
        self.world = world
        self.age = int(age)
        self.frames: deque[tuple[int, dict]] = deque(maxlen=self.age + 1)

    def observe(self, images: bool) -> dict:
        if self.age == 0:
            return self.world.observe(render=images)
        wobs = self.world.observe(render=True)
        step = int(wobs["step"])
        if self.frames and self.frames[-1][0] != step - 1:
            self.frames.clear()
        self.frames.append((step, wobs.pop("images")))
        if images:
            wobs["images"] = self.frames[0][1]
        return wobs


def safety_envelope(ctx):
    """safety.yaml's envelope on the sim robot's kinematics, as the policy node builds it (the
    context's config; read here for a context built without one)."""
    from causeway_core.safety import RejectionLog, SafetyConfig, SafetyEnvelope

    kin = ctx.kinematics
    config = ctx.safety if ctx.safety is not None else SafetyConfig.load()
    return SafetyEnvelope(config, kin.lower, kin.upper, kin.fk, RejectionLog())


class Driver:
    """One controller driving the sim world at 10 Hz (observe / plan / joint_target / envelope).

    ``camera``: the :class:`CameraLag` to observe through (default: a new one at eval.yaml's
    ``render.image_age_steps``); pass the previous driver's to keep its image history.
    ``envelope``: the :class:`~causeway_core.safety.SafetyEnvelope` every command passes (default:
    a new one, :func:`safety_envelope`); pass the previous driver's to carry its motion state."""

    def __init__(self, ctx, controller, camera: CameraLag | None = None, envelope=None):
        self.ctx = ctx
        self.world = ctx.world
        self.camera = camera or CameraLag(ctx.world, ctx.config.render.image_age_steps)
        self.envelope = envelope or safety_envelope(ctx)
        self.gripper_command: float | None = None  # the last closure sent (a hold leaves it)
        self.controller = controller
        self.n = controller.config.n_action_steps
        self.chunk: np.ndarray | None = None
        self.k = 0
        self.last_action = np.zeros(7)
        self.last_obs = None
        self.stats = Counter()
        self.write_norms: list[float] = []
        self.phases: list[str] = []
        self.on_decision = None  # called with each schedule decision, before that step's action

    def replan_now(self) -> None:
        self.chunk = None

    def step(self) -> tuple[dict, Any]:
        world = self.world
        need_plan = self.chunk is None or self.k >= min(self.n, len(self.chunk))
        wobs = self.camera.observe(images=need_plan)
        tags = self.ctx.tag_objects
        ro = robot_observation(wobs, tags.positions(wobs) if tags is not None else None)
        decision = self.controller.observe(ro)
        if decision is not None:
            self.phases.append(decision.phase.value)
            if self.on_decision is not None:
                self.on_decision(decision)
        if need_plan:
            from causeway_core.controller import PlanError

            try:
                plan = self.controller.plan(ro)
                self.chunk, self.k = plan.chunk, 0
                self.stats["plans"] += 1
                if plan.mode == "causeway":
                    self.stats["write_plans"] += 1
                    self.write_norms.append(plan.write_norm)
                if plan.fallback:
                    self.stats["write_fallbacks"] += 1
            except PlanError:
                self.stats["plan_errors"] += 1
                self.chunk = np.tile(np.r_[np.zeros(6), self.last_action[6]], (1, 1))
                self.k = 0
        action = np.asarray(self.chunk[self.k], dtype=float)
        self.k += 1
        q, g, ok = self.controller.joint_target(ro.joint_positions, action)
        if not ok:
            self.stats["ik_not_converged"] += 1
        verdict = self.envelope.check_target(ro.joint_positions, q, world.dt, ok)
        if verdict.accepted:
            q = verdict.command
            self.gripper_command = g
        else:  # the node's hold: stop at the measured joints, the gripper not commanded
            q = ro.joint_positions
            g = self.gripper_command if self.gripper_command is not None else ro.gripper_closure
        self.last_action, self.last_obs = action, ro
        return world.step_joints(q, g, render=False), decision

    def envelope_record(self) -> dict[str, Any]:
        """What the envelope did over the trial: holds by cause, commands rate-limited."""
        return {"envelope_holds": dict(self.envelope.log.counts), "rate_limited": int(self.envelope.log.rate_limited)}

    def hand_over(self, other) -> None:
        """Give ``other`` (a fresh controller) this controller's last observation and action."""
        if self.last_obs is not None:
            other.observe(self.last_obs)
            other.joint_target(self.last_obs.joint_positions, self.last_action)


class ReachMonitor:
    """Reach of B's handoff neighbourhood (T* of the current gripper phase), any method."""

    def __init__(self, ctx, task: str):
        from causeway_core.state import CLOSED_PHASE, OPEN_PHASE

        self.ctx, self.task = ctx, ctx.library[task]
        self.targets = ctx.reentry[task].targets
        self.open, self.closed = OPEN_PHASE, CLOSED_PHASE
        self.previous_closure: float | None = None
        self.reached_step: int | None = None
        self.phase = OPEN_PHASE  # gripper phase of the T* measured against at the last update

    def update(self, world_obs: dict, command: float, step: int) -> bool:
        from causeway_core.state import gripper_state
        from causeway_core.targets import in_neighbourhood

        objs = {n: p for n, (p, _q) in world_obs["objects"].items()}
        p, R = world_obs["ee_position"], world_obs["ee_rotation"]
        g = gripper_state(float(world_obs["gripper"]), float(np.clip(command, 0, 1)), self.ctx.basin_config.gripper,
                          previous_closure=self.previous_closure, tcp_position=p, object_positions=objs)
        self.previous_closure = float(world_obs["gripper"])
        holds_ob = g.holding and g.held_object == self.task.manipulated_object
        phase = self.closed if (self.task.has_grasp and holds_ob and self.closed in self.targets.targets) else self.open
        self.phase = phase
        p_star, R_star = self.targets[phase].world_pose(objs)
        inside = in_neighbourhood(p, R, p_star, R_star, self.ctx.schedule_config.neighbourhood)
        if inside and self.reached_step is None:
            self.reached_step = step
        return inside


class GraspMonitor:
    """How a grasp of B's object went (what a failed pick-and-place trial failed at): the first
    step both finger pads touch o_B (``SimWorld.held_object``), the TCP height above o_B's frame
    then (m; the expert's is ``bowl_grasp_dz`` / ``corn_grasp_dz`` below it), the steps held,
    the highest lift of o_B above its height at the grasp (m) and the mean closure command while
    held. Nothing for tasks without a grasp (button)."""

    def __init__(self, ctx, task: str):
        self.object = ctx.library[task].manipulated_object if ctx.library[task].has_grasp else None
        self.grasp_step: int | None = None
        self.grasp_tcp_height: float | None = None
        self.object_z_at_grasp = 0.0
        self.lift = 0.0
        self.commands: list[float] = []

    def update(self, world_obs: dict, command: float, step: int) -> None:
        if self.object is None or world_obs["held"] != self.object:
            return
        z = float(world_obs["objects"][self.object][0][2])
        if self.grasp_step is None:
            self.grasp_step, self.object_z_at_grasp = step, z
            self.grasp_tcp_height = float(world_obs["ee_position"][2]) - z
        self.lift = max(self.lift, z - self.object_z_at_grasp)
        self.commands.append(float(np.clip(command, 0.0, 1.0)))

    def summary(self) -> dict[str, Any]:
        return {"grasp_step": self.grasp_step, "grasp_tcp_height_m": self.grasp_tcp_height,
                "held_steps": len(self.commands), "lift_m": self.lift,
                "closure_command_held": float(np.mean(self.commands)) if self.commands else None}


def switch_state_summary(ctx, controller, task_b: str, world) -> dict[str, Any]:
    """ξ^B at the switch: inside S_B(g)? failing components; F(s) (Eq. 3)."""
    from causeway_core.state import executable_set

    wobs = world.observe(render=False)
    ro = robot_observation(wobs)
    g = controller.gripper(ro)
    p, R = wobs["ee_position"], wobs["ee_rotation"]
    F = executable_set(ctx.reentry.basins, ctx.library, p, R, g, ro.object_positions)
    return {"executable_set": list(F), "in_basin": task_b in F, "held_at_switch": wobs["held"],
            "gripper_at_switch": float(wobs["gripper"])}


def start_bare(spec: TrialSpec, ctx, task: str, seed: int | None = None) -> Driver:
    """Seed the trial (``seed``, default the trial's own), reset the scene for ``task`` at (k, r)
    and give it to a bare controller instructed with ℓ_task: the start of every trial (from
    scratch, the A phase of a switch, the source rollout of a diagnostic)."""
    seed_everything(spec.seed if seed is None else seed)
    ctx.world.reset(task, spec.init_index, spec.rollout, render=False)
    if ctx.tag_objects is not None:
        ctx.tag_objects.reset()
    controller, _ = build_controller(ctx, "bare")
    controller.instruct(ctx.library[task].instruction)
    return Driver(ctx, controller)


def _plan_stats(stats: Counter, write_norms: list[float]) -> dict[str, Any]:
    return {"plans": int(stats["plans"]), "write_plans": int(stats["write_plans"]),
            "mean_write_norm": float(np.mean(write_norms)) if write_norms else 0.0,
            "write_fallbacks": int(stats["write_fallbacks"]),
            "plan_errors": int(stats["plan_errors"]),
            "ik_not_converged": int(stats["ik_not_converged"])}


def _provenance(ctx, t0: float) -> dict[str, Any]:
    import torch

    return {"dev_untrained": bool(ctx.dev_untrained), "torch_threads": int(torch.get_num_threads()),
            "wall_s": time.perf_counter() - t0, **ctx.provenance}


def run_scratch_trial(spec: TrialSpec, ctx) -> dict[str, Any]:
    """ρ_B sample: ℓ_B from the clean initial state (k, r) for ``target_horizon`` steps."""
    t0 = time.perf_counter()
    horizon = ctx.config.protocol.target_horizon
    world = ctx.world
    driver = start_bare(spec, ctx, spec.target)
    reach = ReachMonitor(ctx, spec.target)
    grasp = GraspMonitor(ctx, spec.target)
    steps = 0
    success = world.success(spec.target)
    while steps < horizon and not success:
        wobs, _ = driver.step()
        reach.update(wobs, float(driver.last_action[6]), steps)
        grasp.update(wobs, float(driver.last_action[6]), steps)
        steps += 1
        success = world.success(spec.target)
    return {"success": bool(success), "steps": steps, "reached": reach.reached_step is not None,
            "reach_step": reach.reached_step, **grasp.summary(), **_plan_stats(driver.stats, driver.write_norms),
            **driver.envelope_record(), **_provenance(ctx, t0)}


def run_switch_trial(spec: TrialSpec, ctx) -> dict[str, Any]:
    """ρ_{A→B}(s_τ) sample of ``spec.method`` (module docstring)."""
    t0 = time.perf_counter()
    cfg = ctx.config.protocol
    world, lib = ctx.world, ctx.library
    driver_a = start_bare(spec, ctx, spec.source)
    initial_objects = object_positions(world)
    switch_at = None if spec.timing == "done" else int(spec.timing)
    limit = cfg.source_horizon if switch_at is None else switch_at
    step = 0
    source_completed = world.success(spec.source)
    while step < limit and not (switch_at is None and source_completed):
        driver_a.step()
        step += 1
        source_completed = source_completed or world.success(spec.source)
    switch_step = step
    world.button_pressed = False  # B = button counts only a press after the switch (module docstring)

    controller, contrastive = build_controller(ctx, spec.method)
    driver_a.hand_over(controller)
    summary = switch_state_summary(ctx, controller, spec.target, world)
    if contrastive is not None:
        contrastive.set_source(lib[spec.source].instruction)
    update = controller.instruct(lib[spec.target].instruction)
    reach = ReachMonitor(ctx, spec.target)
    reference: dict[str, Any] = {}
    t_after = 0
    success = world.success(spec.target)
    last_cmd = float(driver_a.last_action[6])

    records: dict[str, Any] = {}

    def record(at: str, phase: str) -> None:
        records.setdefault("handoff_state", handoff_state(ctx, world, spec.target, phase, initial_objects, t_after, at))

    if spec.method == "placement":
        reference = place_at_target(ctx, world, spec.target)
        controller.observe(robot_observation(world.observe(render=False)))
        last_cmd = float(reference["gripper_closure"])
        controller.joint_target(world.arm_q(), np.r_[np.zeros(6), last_cmd])
        record("handoff", OPEN_PHASE)
    elif spec.method in ("servo_single", "servo_wrist_first"):
        servo = ServoReference(ctx, spec.target, wrist_first=spec.method == "servo_wrist_first")
        servo.start(world)
        while t_after < cfg.target_horizon and not success:
            a = servo.act(world)
            if a is None:
                break
            wobs = world.step(a, render=False)
            last_cmd = float(a[6])
            reach.update(wobs, last_cmd, t_after)
            t_after += 1
            success = world.success(spec.target)
        reference = {"servo_steps": servo.steps, "servo_end": servo.done_reason or "horizon/success",
                     "target_phase": servo.target_phase}
        record("handoff", servo.target_phase)
        wobs = world.observe(render=False)
        controller.observe(robot_observation(wobs))
        controller.joint_target(world.arm_q(), np.r_[np.zeros(6), last_cmd])

    # B's driver goes on with A's image history, unless placement teleported the arm (no step passed),
    # and with A's envelope: at rest after a reference moved the arm by itself
    camera = None if spec.method == "placement" else driver_a.camera
    if reference:
        driver_a.envelope.reset_motion()
    driver_b = Driver(ctx, controller, camera=camera, envelope=driver_a.envelope)
    driver_b.gripper_command = last_cmd if reference else driver_a.gripper_command

    def on_decision(decision) -> None:  # the state the write hands to the policy (eval.handoff)
        if decision.phase.value == "handoff":
            record("handoff", reach.phase)

    driver_b.on_decision = on_decision
    handoff_step = None
    while t_after < cfg.target_horizon and not success:
        wobs, decision = driver_b.step()
        if decision is not None and decision.phase.value == "handoff" and handoff_step is None:
            handoff_step = t_after
        reach.update(wobs, float(driver_b.last_action[6]), t_after)
        t_after += 1
        success = world.success(spec.target)
    record("end", reach.phase)
    stats = driver_a.stats + driver_b.stats
    return {
        "success": bool(success),
        "reached": reach.reached_step is not None,
        "reach_step": reach.reached_step,
        "switch_step": switch_step,
        "steps_after_switch": t_after,
        "source_completed": bool(source_completed),
        "engaged": bool(update.engaged),
        "first_phase": driver_b.phases[0] if driver_b.phases else None,
        "phase_steps": dict(Counter(driver_b.phases)),
        "phase_trace": phase_trace(driver_b.phases),
        "handoff_step": handoff_step,
        **_plan_stats(stats, driver_b.write_norms),
        **driver_b.envelope_record(),
        **records,
        "reference": reference,
        **summary,
        **_provenance(ctx, t0),
    }


def phase_trace(phases: list[str]) -> list[list]:
    """The schedule's phases after the switch as [[first step, phase], ...], one entry per
    change: the form of ``causeway demo``'s phase trace on the ROS stack (there in seconds), so a
    harness trial and a ROS run compare phase by phase (how often RELEASE came back, say)."""
    trace: list[list] = []
    for step, phase in enumerate(phases):
        if not trace or trace[-1][1] != phase:
            trace.append([step, phase])
    return trace


def run_trial(spec: TrialSpec, ctx) -> dict[str, Any]:
    """Dispatch on the trial kind (switch and scratch here; diagnostics in
    :mod:`causeway_core.eval.diagnostics`); the result also names the re-planning period it ran at."""
    if spec.kind == "switch":
        result = run_switch_trial(spec, ctx)
    elif spec.kind == "scratch":
        result = run_scratch_trial(spec, ctx)
    else:
        from causeway_core.eval import diagnostics

        result = diagnostics.run_diagnostic_trial(spec, ctx)
    return {**result, "n_action_steps": ctx.n_action_steps}


__all__ = ["CameraLag", "Driver", "ReachMonitor", "safety_envelope", "object_positions", "phase_trace", "robot_observation",
           "run_scratch_trial", "run_switch_trial", "run_trial", "seed_everything", "start_bare"]
