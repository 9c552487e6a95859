"""The Dockerfile and .dockerignore, checked without a Docker engine (there is none in the build
environment): the base is pinned by digest, Python packages come from exactly requirements/lock.txt
into a venv (never pip over apt's Python), EGL is enabled, and the build context leaves out the
developer's venv, build trees, run outputs and the git history."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
DOCKERFILE = ROOT / "Dockerfile"
DOCKERIGNORE = ROOT / ".dockerignore"
VENV = "/causeway/.venv"


def instructions(text: str) -> list[tuple[str, str]]:
    """(INSTRUCTION, arguments) per Dockerfile instruction: comments dropped, continuations joined."""
    out, buf = [], ""
    for raw in text.splitlines():
        line = raw.strip()
        if not buf and (not line or line.startswith("#")):
            continue
        if buf and line.startswith("#"):  # a comment inside a continued instruction
            continue
        if line.endswith("\\"):
            buf += line[:-1] + " "
            continue
        buf += line
        word, _, rest = buf.strip().partition(" ")
        out.append((word.upper(), rest.strip()))
        buf = ""
    assert not buf, "Dockerfile ends inside a continued line"
    return out


def shell_commands(run_args: str) -> list[list[str]]:
    """The simple commands of a RUN line (split at &&, ||, ;), as argument lists."""
    lexer = shlex.shlex(run_args, posix=True, punctuation_chars=";&|")
    lexer.whitespace_split = True
    commands, current = [], []
    for token in lexer:
        if token in ("&&", "||", ";", "|", "&"):
            if current:
                commands.append(current)
            current = []
        else:
            current.append(token)
    if current:
        commands.append(current)
    return commands


def pip_installs(commands: list[list[str]]) -> list[tuple[str, list[str]]]:
    """(interpreter or pip executable, arguments after `install`) of every pip install."""
    found = []
    for cmd in commands:
        for i, word in enumerate(cmd):
            base = word.rsplit("/", 1)[-1]
            if (base in ("pip", "pip3") or re.fullmatch(r"pip3\.\d+", base)) and (i == 0 or cmd[i - 1] != "-m"):
                if i + 1 < len(cmd) and cmd[i + 1] == "install":
                    found.append((word, cmd[i + 2:]))
            elif re.fullmatch(r"python3?(\.\d+)?", base) and cmd[i + 1:i + 4] == ["-m", "pip", "install"]:
                found.append((word, cmd[i + 4:]))
    return found


@pytest.fixture(scope="module")
def parsed():
    steps = instructions(DOCKERFILE.read_text())
    runs = [shell_commands(args) for kind, args in steps if kind == "RUN"]
    return steps, runs


def test_base_is_the_official_ros_jazzy_pinned_by_digest(parsed):
    steps, _ = parsed
    froms = [args for kind, args in steps if kind == "FROM"]
    assert len(froms) == 1, froms
    assert re.fullmatch(r"ros:jazzy@sha256:[0-9a-f]{64}", froms[0]), froms[0]


def test_pip_installs_exactly_the_lock_into_a_venv(parsed):
    steps, runs = parsed
    commands = [c for run in runs for c in run]
    venvs = [c for c in commands if c[:3] in (["python3", "-m", "venv"], ["python", "-m", "venv"])]
    assert len(venvs) == 1, venvs
    assert venvs[0][-1] == VENV and "--system-site-packages" not in venvs[0]  # no apt Python inside

    installs = pip_installs(commands)
    assert installs, "the Dockerfile installs nothing with pip"
    for exe, _ in installs:  # every pip is the venv's: nothing goes into apt's Python
        assert exe == f"{VENV}/bin/python", f"pip run by {exe}, not the venv's interpreter"
    lock_installs = [args for _, args in installs if "-r" in args]
    assert lock_installs == [["--no-deps", "-r", "requirements/lock.txt"]], lock_installs
    others = [args for _, args in installs if "-r" not in args]
    # Besides the lock, only the project itself, from its folder, resolving nothing.
    assert others == [["--no-deps", "--no-build-isolation", "-e", "causeway_core"]], others
    for _, args in installs:
        assert "--ignore-installed" not in args and "-I" not in args and "--break-system-packages" not in args

    # The lock is copied in as it is (not filtered) before it is installed.
    order = [(k, a) for k, a in steps if k in ("COPY", "RUN")]
    copy_lock = next(i for i, (k, a) in enumerate(order) if k == "COPY" and a.split()[0] == "requirements/lock.txt")
    run_lock = next(i for i, (k, a) in enumerate(order) if k == "RUN" and "requirements/lock.txt" in a)
    assert copy_lock < run_lock
    assert not any("grep" in a and "lock.txt" in a for k, a in order)
    env = " ".join(a for k, a in steps if k == "ENV")
    assert "PIP_BREAK_SYSTEM_PACKAGES" not in env


def test_apt_installs_no_python_packages_that_the_lock_pins(parsed):
    _, runs = parsed
    apt = [w for run in runs for c in run if c[:2] == ["apt-get", "install"] for w in c[2:] if not w.startswith("-")]
    assert apt, "expected an apt-get install of the system libraries"
    assert not [w for w in apt if w.startswith("ros-jazzy-") or (w.startswith("python3-") and w not in
                                                                  ("python3-venv", "python3-dev"))], apt


def test_egl_is_enabled_for_the_nvidia_runtime(parsed):
    steps, _ = parsed
    env = " ".join(a for k, a in steps if k == "ENV")
    caps = re.search(r"NVIDIA_DRIVER_CAPABILITIES=(\S+)", env)
    assert caps, "NVIDIA_DRIVER_CAPABILITIES is not set"
    assert {"graphics", "compute", "utility"} <= set(caps.group(1).split(","))
    assert "MUJOCO_GL=egl" in env


def test_apt_ros_is_never_sourced():
    text = DOCKERFILE.read_text() + (ROOT / "scripts/docker_entrypoint.sh").read_text()
    code = "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))
    assert "/opt/ros/" not in code
    assert "scripts/env.sh" in (ROOT / "scripts/docker_entrypoint.sh").read_text()


# ------------------------------------------------------------------ .dockerignore


def ignore_patterns() -> list[str]:
    lines = [ln.strip() for ln in DOCKERIGNORE.read_text().splitlines()]
    return [ln for ln in lines if ln and not ln.startswith("#")]


def _match(pattern: str, path: str) -> bool:
    """Docker's rule (moby patternmatcher): a pattern matches a path or any folder above it; `**`
    spans folders, `*` stays within one."""
    pattern = pattern.strip("/")
    regex = ""
    i = 0
    while i < len(pattern):
        if pattern.startswith("**/", i):
            regex += "(?:.*/)?"
            i += 3
        elif pattern.startswith("**", i):
            regex += ".*"
            i += 2
        elif pattern[i] == "*":
            regex += "[^/]*"
            i += 1
        elif pattern[i] == "?":
            regex += "[^/]"
            i += 1
        else:
            regex += re.escape(pattern[i])
            i += 1
    parts = path.split("/")
    return any(re.fullmatch(regex, "/".join(parts[:n])) for n in range(1, len(parts) + 1))


def excluded(path: str, patterns: list[str]) -> bool:
    result = False
    for pat in patterns:  # the last matching pattern wins; `!` re-includes
        if pat.startswith("!"):
            if _match(pat[1:], path):
                result = False
        elif _match(pat, path):
            result = True
    return result


HEAVY = [
    ".git/HEAD", ".git/objects/pack/x.pack", ".venv/bin/python", ".venv/lib/python3.12/site-packages/torch/x.so",
    "ros2_ws/build/causeway_msgs/CMakeCache.txt", "ros2_ws/install/setup.bash", "ros2_ws/log/latest",
    "runs/20261222-demo/bag/bag_0.mcap", ".carry_eval/x/results.jsonl", ".carry/venv", ".carry-foo/x",
    "causeway_ros/causeway_ros/__pycache__/policy_node.cpython-312.pyc", "causeway_core/causeway_core.egg-info/PKG-INFO",
    ".ros_home/log/x", ".stamps/venv", ".pytest_cache/v", ".hypothesis/examples/x", "outputs/x", "logs/x",
]
NEEDED = [
    "requirements/lock.txt", "causeway_core/pyproject.toml", "causeway_core/causeway_core/safety.py",
    "scripts/env.sh", "scripts/build_ws.sh", "scripts/fix_ros_wheel_cmake.py", "scripts/docker_entrypoint.sh",
    "hardware_config/config/safety.yaml", "hardware_config/urdf", "ros2_ws/src/causeway_msgs/package.xml",
    "ros2_ws/src/causeway_ros", "causeway_ros/setup.py", "sim_bridge/sim_bridge/sim_node.py", "checkpoints/sim",
    ".python-version",
]


@pytest.mark.parametrize("path", HEAVY)
def test_dockerignore_leaves_out_heavy_paths(path):
    assert excluded(path, ignore_patterns()), f"{path} would be sent to the build"


@pytest.mark.parametrize("path", NEEDED)
def test_dockerignore_keeps_what_the_build_needs(path):
    assert not excluded(path, ignore_patterns()), f"{path} is needed by the image but ignored"


def test_dockerignore_covers_every_untracked_heavy_folder_of_this_checkout():
    """Whatever the checkout holds that git ignores at the top level (venv, build trees, runs, carry
    folders) stays out of the build context too."""
    patterns = ignore_patterns()
    gitignored = [ln.strip().strip("/") for ln in (ROOT / ".gitignore").read_text().splitlines()
                  if ln.strip() and not ln.startswith("#")]
    for entry in gitignored:
        probe = entry.strip("/").replace("*", "x") + "/f"
        assert excluded(probe, patterns), f".gitignore's {entry!r} is not in .dockerignore"
