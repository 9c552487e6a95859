"""What a run was made of, as MCAP metadata records: run parameters, policy checkpoint
hash, task library and git revision. Written at the start of every file of a bag (record
``causeway_run``) so that a single split file still says where it came from.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from causeway_core.paths import REPO_ROOT, config_file


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a checkpoint: a file, or a directory (sorted relative paths + contents)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"policy checkpoint {path} does not exist")
    digest = hashlib.sha256()
    files = [path] if path.is_file() else sorted(p for p in path.rglob("*") if p.is_file())
    for item in files:
        if path.is_dir():
            digest.update(str(item.relative_to(path)).encode() + b"\0")
        with item.open("rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
    return digest.hexdigest()


def git_revision(repo: Path = REPO_ROOT) -> str:
    """``<sha>`` or ``<sha>-dirty`` of the source tree; ``unknown`` outside a git checkout."""
    try:
        sha = subprocess.run(["git", "-C", str(repo), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(repo), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{sha}-dirty" if dirty else sha


def run_metadata(
    parameters: Mapping[str, Any],
    policy_checkpoint: str | Path | None = None,
    task_library: str | Path | None = None,
) -> dict[str, dict[str, str]]:
    """The ``causeway_run`` record: parameters as JSON, checkpoint path + SHA-256, task library text, git revision."""
    library_path = Path(task_library) if task_library else config_file("tasks.yaml")
    record = {
        "parameters": json.dumps(dict(parameters), sort_keys=True, default=str),
        "policy_checkpoint": str(policy_checkpoint or ""),
        "policy_checkpoint_sha256": file_sha256(policy_checkpoint) if policy_checkpoint else "",
        "task_library_path": str(library_path),
        "task_library": library_path.read_text(),
        "git_revision": git_revision(),
    }
    return {"causeway_run": record}
