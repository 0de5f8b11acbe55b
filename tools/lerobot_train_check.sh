#!/usr/bin/env bash
# The LeRobot check of docs/consumers.md: small xdemo builds -> `xembody export lerobot` (per-robot
# and pooled, with and without cameras) -> lerobot's dataset classes and a short `lerobot-train`
# (ACT, CPU, offline) on each of the four exports. Not part of `make test`: it needs a separate
# venv with lerobot (docs/consumers.md says why), e.g.
#   python3.11 -m venv ~/lerobot-venv && ~/lerobot-venv/bin/pip install lerobot==0.4.4
#
# usage: tools/lerobot_train_check.sh LEROBOT_VENV [WORKDIR]     (from the repository root)
#   WORKDIR (default /tmp/xembody-lerobot-check) receives raw/, tfds_*/, export/, train/ and
#   logs; re-running reuses the recordings (collect is resumable) and rewrites the rest.
#   STEPS (200), BATCH (8), XEMBODY_PYTHON (.venv/bin/python) override the defaults;
#   SKIP_DATA=1 reuses WORKDIR/export as it is.
# Prints one line per dataset check and a table: export, train episodes/frames, steps, loss at
# the first and last log step, wall time.
set -euo pipefail

LEROBOT_VENV=${1:?usage: tools/lerobot_train_check.sh LEROBOT_VENV [WORKDIR]}
WORK=${2:-/tmp/xembody-lerobot-check}
STEPS=${STEPS:-200}
BATCH=${BATCH:-8}
PY=${XEMBODY_PYTHON:-.venv/bin/python}
EXPORTS="img_panda img_all lowdim_panda lowdim_all"
[ -x "$LEROBOT_VENV/bin/lerobot-train" ] || { echo "error: no $LEROBOT_VENV/bin/lerobot-train" >&2; exit 2; }
mkdir -p "$WORK"
export MUJOCO_GL=${MUJOCO_GL:-egl} TF_CPP_MIN_LOG_LEVEL=2
# lerobot offline: no hub, no weight download. One thread: on a shared 2-core machine torch's
# default two OpenMP threads were 4-20x slower per step (spin-waiting under load).
export HF_HUB_OFFLINE=1 HF_DATASETS_OFFLINE=1 OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}

if [ "${SKIP_DATA:-0}" != 1 ]; then
    COLLECT="--task Lift --robots panda,ur5e --episodes 6 --sessions 3 --workers 1 --no-progress"
    # shellcheck disable=SC2086
    "$PY" -m xembody collect $COLLECT --image-size 64 --out "$WORK/raw_img"
    # shellcheck disable=SC2086
    "$PY" -m xembody collect $COLLECT --image-size 0 --raw "$WORK/raw_lowdim"
    for kind in img lowdim; do
        "$PY" -m xembody build --raw "$WORK/raw_$kind" --data-dir "$WORK/tfds_$kind" \
            --configs panda,all --image-size 64 --no-progress
        for config in panda all; do
            "$PY" -m xembody export lerobot "xdemo/$config" --data-dir "$WORK/tfds_$kind" \
                --out "$WORK/export/${kind}_$config" --overwrite
        done
    done
fi

# shellcheck disable=SC2086
"$LEROBOT_VENV/bin/python" tools/lerobot_dataset_check.py "$WORK/export" $EXPORTS

# ACT small enough for a CPU: resnet18 from scratch (no weight download), a 64-wide transformer,
# 10-step action chunks. The default export holds the train split only: no --dataset.episodes,
# and lerobot-train must report exactly the train episodes of meta/xembody.json.
ACT="--policy.type=act --policy.device=cpu --policy.push_to_hub=false
     --policy.pretrained_backbone_weights=null --policy.dim_model=64 --policy.n_heads=2
     --policy.dim_feedforward=128 --policy.n_encoder_layers=1 --policy.n_vae_encoder_layers=1
     --policy.latent_dim=8 --policy.chunk_size=10 --policy.n_action_steps=10
     --policy.optimizer_lr=1e-4 --wandb.enable=false --num_workers=0 --save_checkpoint=false"
LOG_FREQ=$(( STEPS / 4 > 0 ? STEPS / 4 : 1 ))
rows=()
for name in $EXPORTS; do
    root="$WORK/export/$name"
    train_episodes=$("$LEROBOT_VENV/bin/python" -c \
        "import json,sys; m=json.load(open(sys.argv[1])); assert m['split']=='train'; print(len(m['splits']['train']))" \
        "$root/meta/xembody.json")
    out="$WORK/train/$name"
    rm -rf "$out"
    begin=$(date +%s)
    # shellcheck disable=SC2086
    "$LEROBOT_VENV/bin/lerobot-train" --dataset.repo_id="xdemo_$name" --dataset.root="$root" \
        $ACT --steps="$STEPS" --batch_size="$BATCH" \
        --log_freq="$LOG_FREQ" --output_dir="$out" >"$WORK/train_$name.log" 2>&1 \
        || { echo "error: lerobot-train on $name failed, see $WORK/train_$name.log" >&2
             tail -20 "$WORK/train_$name.log" >&2; exit 1; }
    wall=$(( $(date +%s) - begin ))
    frames=$(grep -o "dataset.num_frames=[0-9]*" "$WORK/train_$name.log" | head -1 | cut -d= -f2)
    n_eps=$(grep -o "dataset.num_episodes=[0-9]*" "$WORK/train_$name.log" | head -1 | cut -d= -f2)
    [ "$n_eps" = "$train_episodes" ] || { echo "error: $name: lerobot-train saw $n_eps episodes, \
the train split has $train_episodes" >&2; exit 1; }
    losses=$(grep -o "step:[0-9KM]* .* loss:[0-9.]*" "$WORK/train_$name.log" \
        | sed -E 's/step:([0-9KM]*) .* loss:([0-9.]*)/\1=\2/')
    first=$(echo "$losses" | head -1)
    last=$(echo "$losses" | tail -1)
    grep -q "End of training" "$WORK/train_$name.log" \
        || { echo "error: $name: no 'End of training' in the log" >&2; exit 1; }
    rows+=("$name | $n_eps / $frames | $STEPS | $first | $last | ${wall} s")
done
echo
echo "export | train episodes / frames | steps | loss (step=value), first log | last log | wall"
printf '%s\n' "${rows[@]}"
