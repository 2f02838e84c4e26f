#!/usr/bin/env bash
# Reproduces the shipped Where2Imagine model (T = 11) from nothing, in the built-in world:
#
#   1. houses + ObjectNav episodes: a train split and a val split (disjoint houses)
#   2. human-like demonstrations of both (Habitat-Web episode format)
#   3. the (I_t, P_{t+T}) pairs dataset: train houses / held-out val houses, the paper's filters
#      (depth, |theta| <= 30 deg) and one of ours: pairs that moved less than MIN_DISTANCE in T frames
#      are dropped (a look-around or a pause says where a person stood, not where they walk next)
#   4. training (ResNet-18 from scratch, mirrored images with mirrored labels; re-running resumes from
#      the last checkpoint); the export holds the weights of the lowest held-out loss
#   5. the fp16 export copied to src/imaginenav/checkpoints/where2imagine_t11.safetensors (+ .json)
#   6. evaluation on the val houses: held-out loss, the appendix A.2 table and figure 7
#
# Each step is skipped when its output exists (steps 2-4 also resume part-way work), so running the
# script again after an interruption continues. Sizes are set for about 75 minutes on 2 CPU cores,
# from these measurements on 4 houses x 20 episodes (2 cores, other work running):
#   world make            ~3.7 s per house                          ->  3 min for 48 houses
#   demonstrations        ~12 s per house with 2 workers (~87 steps per episode, ~100 steps/s per
#                         worker; ~1740 frames per house)           -> 10 min (val adds the reference)
#   pairs dataset         ~4 s per house (~420 pairs per house kept: theta and depth filters)
#                                                                   ->  3 min, ~17k train pairs
#   training              ~35 images/s at 128 px, batch 64          -> 55 min for 1800 steps
#   evaluation            ~2 min
# Override them with the environment variables below, e.g. a smoke test:
#
#   TRAIN_HOUSES=2 VAL_HOUSES=1 EPISODES_PER_HOUSE=3 MAX_STEPS=20 IMAGE_SIZE=64 EVAL_POSES=4 \
#     WORK=/tmp/w2i_smoke INSTALL=0 scripts/train_where2imagine.sh
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup_env.sh"   # cd to the repository root, .venv ready

WORK="${WORK:-data/where2imagine}"            # everything this script makes, but the shipped model
SEED="${SEED:-0}"                             # world seed (splits take disjoint houses)
TRAIN_HOUSES="${TRAIN_HOUSES:-40}"
VAL_HOUSES="${VAL_HOUSES:-8}"
EPISODES_PER_HOUSE="${EPISODES_PER_HOUSE:-20}"
WORKERS="${WORKERS:-2}"                       # processes for the demonstrations
T="${T:-11}"                                  # the paper's best sampling step (table 3)
IMAGE_SIZE="${IMAGE_SIZE:-128}"               # stored images and network input, pixels (<= 128)
MAX_STEPS="${MAX_STEPS:-1800}"                # training steps of BATCH_SIZE (~35 min at 96 px on 2 cores)
MIN_DISTANCE="${MIN_DISTANCE:-1.0}"           # drop pairs that moved less in T frames (look-arounds, pauses), metres
BATCH_SIZE="${BATCH_SIZE:-64}"
THREADS="${THREADS:-2}"
EVAL_POSES="${EVAL_POSES:-50}"
INSTALL="${INSTALL:-1}"                       # 1: copy the model into the package (src/imaginenav/checkpoints)

IMAGINENAV=".venv/bin/imaginenav"
WORLD="$WORK/world"
DEMOS="$WORK/demos"
PAIRS="$WORK/pairs_t$T"
RUN="$WORK/run_t$T"
MODEL="$RUN/where2imagine_t$T"
SHIPPED="src/imaginenav/checkpoints/where2imagine_t$T"
# One llvmpipe thread per renderer: the demonstration workers already use both cores.
export LP_NUM_THREADS="${LP_NUM_THREADS:-1}"

step() { echo "[where2imagine $(date +%H:%M:%S)] $*" >&2; }
timed() { local t0=$SECONDS; "$@"; step "  ... $((SECONDS - t0)) s"; }

# 1. houses and episodes
for split in train val; do
  houses=$TRAIN_HOUSES; [ "$split" = val ] && houses=$VAL_HOUSES
  if [ -f "$WORLD/$split/$split.json.gz" ]; then
    step "world $split: done ($WORLD/$split)"
  else
    step "world $split: $houses houses x $EPISODES_PER_HOUSE episodes"
    timed "$IMAGINENAV" world make --split "$split" --houses "$houses" --episodes-per-house "$EPISODES_PER_HOUSE" \
      --seed "$SEED" --out "$WORLD" --overwrite
  fi
done

# 2. demonstrations (resumes per house from $DEMOS/<split>/_progress)
for split in train val; do
  if [ -f "$DEMOS/$split/demonstrations_summary.json" ]; then
    step "demonstrations $split: done ($DEMOS/$split)"
  else
    step "demonstrations $split"
    # The shortest-path reference (for the summary's SPL comparison) only on val, to save time.
    reference=(--no-reference); [ "$split" = val ] && reference=()
    timed "$IMAGINENAV" where2imagine demos --world "$WORLD" --split "$split" --out "$DEMOS" --workers "$WORKERS" \
      --seed "$SEED" "${reference[@]}" --no-progress
  fi
done

# 3. the pairs dataset (build_dataset resumes an unfinished build and returns at once when complete)
if [ -f "$PAIRS/manifest.json" ] && [ ! -f "$PAIRS/build_state.json" ]; then
  step "pairs T=$T: done ($PAIRS)"
else
  step "pairs T=$T at $IMAGE_SIZE px"
  LP_NUM_THREADS=2 timed "$IMAGINENAV" where2imagine build --demos "$DEMOS" --world "$WORLD" --train-split train --val-split val \
    --T "$T" --image-size "$IMAGE_SIZE" --min-distance "$MIN_DISTANCE" --out "$PAIRS" --no-progress
fi

# 4. training (resumes from the latest checkpoint in $RUN; exports $MODEL.safetensors when finished)
if [ -f "$MODEL.safetensors" ]; then
  step "training: done ($MODEL.safetensors)"
else
  step "training: $MAX_STEPS steps of $BATCH_SIZE at $IMAGE_SIZE px"
  timed "$IMAGINENAV" where2imagine train --data-dir "$PAIRS" --out-dir "$RUN" --input-size "$IMAGE_SIZE" \
    --max-steps "$MAX_STEPS" --batch-size "$BATCH_SIZE" --threads "$THREADS" --num-workers 0 --seed "$SEED" --no-progress \
    --hflip --export-weights best
fi
[ -f "$MODEL.safetensors" ] || { step "training did not finish; run this script again to resume"; exit 1; }

# 5. the shipped model
if [ "$INSTALL" = 1 ]; then
  mkdir -p "$(dirname "$SHIPPED")"
  if cmp -s "$MODEL.safetensors" "$SHIPPED.safetensors" && cmp -s "$MODEL.json" "$SHIPPED.json"; then
    step "shipped model: up to date ($SHIPPED.safetensors)"
  else
    cp "$MODEL.safetensors" "$SHIPPED.safetensors"
    cp "$MODEL.json" "$SHIPPED.json"
    step "shipped model: copied to $SHIPPED.safetensors (+ .json)"
  fi
fi

# 6. evaluation on the held-out houses
if [ -f "$RUN/eval/evaluation.json" ]; then
  step "evaluation: done ($RUN/eval)"
else
  step "evaluation: held-out loss and $EVAL_POSES poses of the val houses"
  LP_NUM_THREADS=2 timed "$IMAGINENAV" where2imagine evaluate --checkpoint "$MODEL.safetensors" --world "$WORLD" --split val \
    --data-dir "$PAIRS" --poses "$EVAL_POSES" --threads "$THREADS" --out "$RUN/eval"
fi
step "all done: model $MODEL.safetensors, evaluation $RUN/eval"
