"""Typed configuration: the shipped YAML loads, and bad values are rejected naming the key."""

from __future__ import annotations

import math
import textwrap

import pytest

from causeway_core.config import (
    BasinTolerances,
    ConfigError,
    GainProfile,
    ScheduleConfig,
    load_basin_config,
    load_gain_profile,
    load_gain_profiles,
    load_schedule_config,
)


def test_shipped_files_load_with_the_paper_defaults():
    profiles = load_gain_profiles()
    assert {"flow", "parallel", "diffusion", "pi05"} <= set(profiles)
    cfg = load_schedule_config()
    assert (cfg.gamma_rad, cfg.n_gamma, cfg.n_dwell) == (0.3, 20, 15)
    assert cfg.early_handoff_steps == 2
    tol = load_basin_config().tolerances
    assert (tol.position_m, tol.approach_axis_deg, tol.roll_positive_rad, tol.roll_negative_rad) == (
        0.030, 20.0, 0.5, 0.15)
    assert tol.approach_axis_rad == pytest.approx(math.radians(20))


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


@pytest.mark.parametrize(
    "body, msg",
    [
        ("schedule:\n  gamma_rad: 0.0\n", r"schedule\.gamma_rad must be > 0"),
        ("schedule:\n  gamma_rad: -0.3\n", r"schedule\.gamma_rad must be > 0"),
        ("schedule:\n  gamma_rad: .nan\n", r"schedule\.gamma_rad must be finite"),
        ("schedule:\n  gamma_rad: .inf\n", r"schedule\.gamma_rad must be finite"),
        ("schedule:\n  gamma: 0.3\n", r"unknown key\(s\) \['gamma'\]"),
        ("schedule:\n  n_gamma: 2.5\n", r"schedule\.n_gamma must be an integer"),
        ("schedule:\n  n_dwell: true\n", r"schedule\.n_dwell must be an integer"),
        ("schedule:\n  gamma_rad: fast\n", r"schedule\.gamma_rad must be a number"),
        ("schedule:\n  release_opening: 1.5\n", r"schedule\.release_opening must lie in"),
        ("schedule:\n  neighbourhood:\n    position_m: -1\n", r"schedule\.neighbourhood\.position_m must be > 0"),
        ("schedule:\n  neighbourhood:\n    radius: 1\n", r"schedule\.neighbourhood: unknown key"),
        ("schedule:\n  target_rule:\n    approach_offset_m: 0\n", r"target_rule\.approach_offset_m must be > 0"),
        ("schedul:\n  gamma_rad: 0.3\n", r"unknown top-level key"),
        ("schedule: [1, 2]\n", r"schedule must be a mapping"),
    ],
)
def test_schedule_rejections_name_the_key(tmp_path, body, msg):
    with pytest.raises(ConfigError, match=msg):
        load_schedule_config(write(tmp_path, "schedule.yaml", body))


def test_partial_schedule_uses_defaults(tmp_path):
    cfg = load_schedule_config(write(tmp_path, "schedule.yaml", "schedule:\n  n_dwell: 3\n"))
    assert cfg.n_dwell == 3 and cfg.gamma_rad == 0.3


@pytest.mark.parametrize(
    "body, msg",
    [
        ("profiles:\n  flow: {position: -1.0, approach: 1, roll_max: 1, gripper: 1}\n",
         r"profiles\.flow\.position must be >= 0"),
        ("profiles:\n  flow: {position: 1.0, approach: .nan, roll_max: 1, gripper: 1}\n",
         r"profiles\.flow\.approach must be finite"),
        ("profiles:\n  flow: {position: 1.0, approach: 1, roll: 1, gripper: 1}\n",
         r"profiles\.flow: unknown key\(s\) \['roll'\]"),
        ("profiles:\n  flow: {position: 1.0, approach: 1, roll_max: 1}\n",
         r"profiles\.flow\.gripper is missing"),
        ("profiles:\n  flow: {position: '1', approach: 1, roll_max: 1, gripper: 1}\n",
         r"profiles\.flow\.position must be a number"),
        ("profiles: {}\n", r"non-empty"),
    ],
)
def test_gain_rejections_name_the_key(tmp_path, body, msg):
    with pytest.raises(ConfigError, match=msg):
        load_gain_profiles(write(tmp_path, "gains.yaml", body))


def test_unknown_gain_profile_lists_known(tmp_path):
    p = write(tmp_path, "gains.yaml", "profiles:\n  flow: {position: 1, approach: 1, roll_max: 1, gripper: 1}\n")
    assert load_gain_profile("flow", p) == GainProfile("flow", 1.0, 1.0, 1.0, 1.0)
    with pytest.raises(ConfigError, match=r"no gain profile 'act'.*\['flow'\]"):
        load_gain_profile("act", p)


@pytest.mark.parametrize(
    "body, msg",
    [
        ("tolerances:\n  position_m: 0\n", r"tolerances\.position_m must be > 0"),
        ("tolerances:\n  roll_negative_rad: -0.15\n", r"tolerances\.roll_negative_rad must be >= 0"),
        ("tolerances:\n  approach_axis_deg: 200\n", r"tolerances\.approach_axis_deg must lie in"),
        ("gripper:\n  full_closure_min: 0.1\n", r"gripper\.full_closure_min .* must exceed open_max_closure"),
        ("demonstrated_set:\n  placement_steps: 0\n", r"demonstrated_set\.placement_steps must be >= 1"),
        ("tolerance:\n  position_m: 0.03\n", r"unknown top-level key"),
    ],
)
def test_basin_rejections_name_the_key(tmp_path, body, msg):
    with pytest.raises(ConfigError, match=msg):
        load_basin_config(write(tmp_path, "basin.yaml", body))


def test_dataclasses_validate_when_built_directly():
    with pytest.raises(ConfigError, match="gamma_rad"):
        ScheduleConfig(gamma_rad=0.0)
    with pytest.raises(ConfigError, match="roll_max"):
        GainProfile("x", 1.0, 1.0, -0.1, 1.0)
    with pytest.raises(ConfigError, match="position_m"):
        BasinTolerances(position_m=math.inf)
