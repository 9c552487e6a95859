"""``causeway average A B [...] --output C``: the uniform average of fine-tuned checkpoints' weights.

A "model soup" (Wortsman et al., ICML 2022): checkpoints fine-tuned from one starting point on the
same task family usually sit in one low-loss basin, and the plain average of their weights can do
better than each of them. Here it is a training step like ``--ema-decay`` (an average over time),
only across fine-tunes: the result's behaviour comes from the trained weights alone.

The checkpoints must share the architecture (``config.json`` equal up to ``n_action_steps``, which
only sets how many of a chunk's actions run) and the normalisation stats (the processors'
safetensors, value for value): an average of networks trained on different normalisations means
nothing. Every floating-point tensor is averaged in float64 and cast back; non-floating tensors
must be equal. The first checkpoint's folder is copied to ``--output`` (so a policy bundle stays a
bundle: ``causeway.yaml``, ``reentry/``, its config), then ``model.safetensors`` is replaced and
``training.json`` records the command and each part's path, sha256 and training record.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import shlex
import shutil
import sys
from pathlib import Path

MODEL_FILE = "model.safetensors"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _check_compatible(first: Path, other: Path) -> None:
    """Refuse checkpoints of different architectures or normalisation stats (names the file)."""
    ca, cb = ({k: v for k, v in json.loads((c / "config.json").read_text()).items() if k != "n_action_steps"}
              for c in (first, other))
    if ca != cb:
        keys = sorted(k for k in set(ca) | set(cb) if ca.get(k) != cb.get(k))
        raise ValueError(f"{other}/config.json differs from {first}/config.json in {keys}")
    stats_a = sorted(p.name for p in first.glob("policy_*processor*.safetensors"))
    stats_b = sorted(p.name for p in other.glob("policy_*processor*.safetensors"))
    if stats_a != stats_b:
        raise ValueError(f"{other} has processor files {stats_b}, {first} has {stats_a}")
    import torch
    from safetensors.torch import load_file

    for name in stats_a:
        a, b = load_file(str(first / name)), load_file(str(other / name))
        same = set(a) == set(b) and all(
            a[k].numel() == b[k].numel() and torch.equal(a[k].double().flatten(), b[k].double().flatten())
            for k in a)  # by value: a scalar count is saved as shape () by some LeRobot versions, (1,) by others
        if not same:
            raise ValueError(f"{other}/{name} differs from {first}/{name}: the checkpoints were trained "
                             "on different normalisation stats")


def average_weights(checkpoints: list[Path]) -> dict:
    """The uniform average of the checkpoints' ``model.safetensors`` tensors (float64 accumulation)."""
    import torch
    from safetensors.torch import load_file

    if len(checkpoints) < 2:
        raise ValueError("averaging needs at least two checkpoints")
    parts = [load_file(str(c / MODEL_FILE)) for c in checkpoints]
    keys = set(parts[0])
    for c, w in zip(checkpoints[1:], parts[1:]):
        if set(w) != keys:
            raise ValueError(f"{c}/{MODEL_FILE} has different tensors: "
                             f"{sorted(keys ^ set(w))[:5]} ...")
    out = {}
    for k in sorted(keys):
        tensors = [w[k] for w in parts]
        if any(t.shape != tensors[0].shape or t.dtype != tensors[0].dtype for t in tensors):
            raise ValueError(f"tensor {k!r} differs in shape or dtype across the checkpoints")
        if tensors[0].is_floating_point():
            mean = sum(t.double() for t in tensors) / len(tensors)
            if not torch.isfinite(mean).all():
                raise ValueError(f"tensor {k!r} is not finite in some checkpoint")
            out[k] = mean.to(tensors[0].dtype).contiguous()
        else:
            if any(not torch.equal(t, tensors[0]) for t in tensors):
                raise ValueError(f"non-floating tensor {k!r} differs across the checkpoints")
            out[k] = tensors[0]
    return out


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(prog="causeway average", description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoints", nargs="+", type=Path, help="checkpoint folders (the first one's files are kept)")
    p.add_argument("--output", required=True, type=Path, help="new folder (must not exist)")
    args = p.parse_args(argv)
    from safetensors.torch import save_file

    for c in args.checkpoints:
        if not (c / MODEL_FILE).is_file():
            raise SystemExit(f"causeway average: {c} has no {MODEL_FILE}")
    if args.output.exists():
        raise SystemExit(f"causeway average: {args.output} exists; name a new folder")
    try:
        for c in args.checkpoints[1:]:
            _check_compatible(args.checkpoints[0], c)
        weights = average_weights(args.checkpoints)
    except ValueError as exc:
        raise SystemExit(f"causeway average: {exc}") from exc
    shutil.copytree(args.checkpoints[0], args.output)
    save_file(weights, str(args.output / MODEL_FILE), metadata={"format": "pt"})
    record = {
        "command": "causeway average " + " ".join(shlex.quote(a) for a in argv),
        "averaged": [
            {"path": str(c), "model_sha256": _sha256(c / MODEL_FILE),
             "training": json.loads((c / "training.json").read_text()) if (c / "training.json").is_file() else None}
            for c in args.checkpoints
        ],
        "model_sha256": _sha256(args.output / MODEL_FILE),
    }
    (args.output / "training.json").write_text(json.dumps(record, indent=2))
    print(f"[average] wrote {args.output}/{MODEL_FILE}: the mean of {len(args.checkpoints)} checkpoints")
    return 0


if __name__ == "__main__":
    sys.exit(main())
