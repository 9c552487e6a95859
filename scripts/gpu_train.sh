#!/usr/bin/env bash
# Train the three sim heads on a GPU machine that has torch but not the project's venv (the lent
# device machine). Inputs travel in .carry/ (git-ignored):
#   .carry/wheels/*.whl              lerobot 0.6.1 + its pure-Python deps (+ transformers 5.5.4)
#   .carry/frames.pt                 FrameTable of data/sim_demos at the gpu preset's image size
#                                    (causeway train --save-frames; records the dataset's sha256)
#   FRAMES="a.pt b.pt ..."           several FrameTables instead (concatenated in order; the device
#                                    carries at most 64 MiB per call, the checkout included, so extra
#                                    tables can be staged into /tmp by earlier calls on the same warm
#                                    machine; CARRY=/tmp/stage reads wheels and embeddings there too)
#   .carry/instruction_embeddings.json  frozen MiniLM vectors of the dataset's instructions
# Preparing .carry/ here for one dataset (what produced the heads of b1c392c):
#   pip download --no-deps -d .carry/wheels lerobot==0.6.1 transformers==5.5.4 tokenizers==0.22.2 \
#       draccus==0.11.6 gymnasium==1.4.0 mergedeep==1.3.4 termcolor==3.4.0 toml==0.10.2 farama-notifications==0.0.6
#   python -c "from causeway_core.policies.sim_vla.training_data import load_frame_table as f; \
#       f('data/sim_demos', 80, num_workers=2).save('.carry/frames.pt')"
#   python -c "from causeway_core.policies.sim_vla.instruction_encoder import SHARED_INSTRUCTION_ENCODER as E; \
#       from causeway_core.tasks import load_task_library as L; \
#       E.encode(sorted({t for k in L().values() for t in k.phrasings()})); E.save('.carry/instruction_embeddings.json')"
# then, with the device tool: run `bash scripts/gpu_train.sh 400` carrying .carry (≤ 64 MiB in all).
# What produced the committed diffusion checkpoint and the bases of parallel and flow (2026-12-17;
# those two were then fine-tuned on the CPU, see their TRAINING.md): three datasets of 120
# episodes each, the grasp-aim + DART demos of seeds 10 and 20 and nominal demos of seed 30
# (docs/results/log/2026-12-history.md), collected before the expert's PRESS phase (33a3ceb); the same
# commands now give the PRESS demos,
#   causeway collect --out data/sim_demos_s$S --seed $S --grasp-aim-range=-0.016,0.002 --action-noise 0.002   # S = 10, 20
#   causeway collect --out data/sim_demos_s30 --seed 30
# read into frame tables that keep the images of every k-th step (every frame's action stays):
#   python -c "from causeway_core.policies.sim_vla.training_data import load_frame_table as f; \
#       f('data/sim_demos_s$S', 80, num_workers=1).with_observation_stride(K).save('.carry/tables/frames_s${S}_stride$K.pt')"
#   (S, K) = (10, 3) 43 MB, (20, 4) 32 MB, (30, 6) 22 MB; 80-px images with DART noise compress little
#   (a whole dataset is 91-94 MB). The device carries at most 64 MiB per call, checkout included, so
#   the checkout goes without checkpoints/ and docs/results/ (6.4 MB; `git rm -r --cached` both, list
#   them in .git/info/exclude, `git reset -- checkpoints docs/results` afterwards) and the tables go in
#   two calls on one warm machine (it stays 30 s after a call): call 1 carries
#   .carry/one/{wheels,instruction_embeddings.json} and the s10 table and copies them to /tmp/stage;
#   call 2, at once, carries the other two tables (+ wheels and embeddings again) and runs
#     CARRY=.carry/one FRAMES="/tmp/stage/frames_s10_stride3.pt .carry/tables/frames_s20_stride4.pt \
#       .carry/tables/frames_s30_stride6.pt" bash scripts/gpu_train.sh 470
#   (.carry/one/ holding wheels/ and instruction_embeddings.json). 10.0-10.2k steps x 256 per head, 440 s.
# Training imports neither transformers nor tokenizers (checked 2026-12-18 with both blocked), so
# their wheels (13.5 of the 16 MB) can stay behind to leave room for tables. A table's images can
# be thinned further without re-reading the dataset: FrameTable.load(p).with_observation_stride(2K)
# of a stride-K table keeps every 2K-th step.
# Fine-tuning a checkpoint instead: INIT_FROM=<dir holding <head>/> LR=1e-4 (causeway train --init-from).
# Weight averaging: EMA=0.999 saves the weights' moving average (causeway train --ema-decay).
# More steps than the preset's 12,000: STEPS=N (the time budget still cuts them to fit). SEED=N: the
# training seed (default 0: the committed heads'). ACTION_NORM=min_max: `--action-normalization`.
# Output: $OUT/ck_<head>.tar, one per head (the device returns files of at most 16 MB each)
# Usage (device): bash scripts/gpu_train.sh [TIME_BUDGET_S]  (each head fits its steps into it)
set -euo pipefail
budget="${1:-420}"
heads="${HEADS:-parallel flow diffusion}"   # HEADS="flow" trains one head with the whole GPU
out="${OUT:-/tmp/out}"
ck="${CK:-/tmp/ck}"                 # CK= and OUT= apart: two runs of one head at once on one machine
mkdir -p "$out" /tmp/site
carry="${CARRY:-.carry}"
[ -d /tmp/site/lerobot ] || python3 -m pip install -q --no-index --no-deps --target /tmp/site "$carry"/wheels/*.whl
python3 -c "import cv2" 2>/dev/null || { mkdir -p /tmp/shim; echo '# shim: lerobot.policies imports cv2 (groot); training never calls it' > /tmp/shim/cv2.py; }
export PYTHONPATH="/tmp/site:$PWD/causeway_core:/tmp/shim" HF_HUB_OFFLINE=1 PYTHONUNBUFFERED=1
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader
python3 -c "import torch, lerobot; print('torch', torch.__version__, 'lerobot', lerobot.__version__)"
pids=()
for head in $heads; do
  python3 -m causeway_core.policies.train --head "$head" --config gpu --device cuda \
    --frames ${FRAMES:-$carry/frames.pt} --instruction-embeddings "$carry/instruction_embeddings.json" \
    --output "$ck/checkpoints/sim/$head" --time-budget-s "$budget" --log-every 1000 \
    --threads 4 --batch-size "${BATCH:-256}" ${INIT_FROM:+--init-from "$INIT_FROM/$head"} ${LR:+--lr "$LR"} \
    ${EMA:+--ema-decay "$EMA"} ${STEPS:+--steps "$STEPS"} ${SEED:+--seed "$SEED"} \
    ${ACTION_NORM:+--action-normalization "$ACTION_NORM"} \
    > "$out/train_$head.log" 2>&1 &
  pids+=($!)
done
status=0
for pid in "${pids[@]}"; do wait "$pid" || status=1; done
tail -n 3 "$out"/train_*.log
for head in $heads; do  # the trained files only: unpacked over checkpoints/sim/<head>, they leave the
  tar -C "$ck" -cf "$out/ck_$head.tar" "checkpoints/sim/$head"  # bundle's causeway.yaml and reentry/ as they are
done
exit $status
