#!/usr/bin/env bash
# The README's evaluation table: the standard protocol (200 test episodes over 50 test houses,
# `imaginenav eval --benchmark standard`) for random, FBE and the five rows of the paper's table 2,
# each with the learned perception (the plain names: the segmentation model reads the observed and
# the imagined views) and with the oracle's (`-oracle-perception`: ground-truth labels), with the
# paired comparisons that decide between rows. Resumable: the same command again skips the
# episodes already in $OUT/results.jsonl (methods run one after another, so rows finish in order);
# after each method the results and tables are copied to docs/eval/standard/, so a run cut short
# keeps what it finished, and a fresh clone (no $OUT yet) resumes from the rows committed there.
#
#   bash scripts/benchmark_table.sh                          # every row (hours on 2 cores)
#   METHODS=random,fbe bash scripts/benchmark_table.sh       # some rows; later runs add the others
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/setup_env.sh"   # cd to the repository root, .venv ready

OUT="${OUT:-outputs/benchmark_standard}"
DOCS="${DOCS:-docs/eval/standard}"
WORKERS="${WORKERS:-2}"
O="-oracle-perception"
ORACLE_ROWS="random,fbe$O,no-imagination$O,uniform-oracle$O,imaginenav-oracle$O,uniform-warp$O,imaginenav$O,uniform-warp-no-pullback$O,imaginenav-no-pullback$O"
LEARNED_ROWS="imaginenav,no-imagination,uniform-warp,fbe,imaginenav-oracle,uniform-oracle,imaginenav-memory-keyframes,uniform-warp-no-pullback,imaginenav-no-pullback"
METHODS="${METHODS:-$ORACLE_ROWS,$LEARNED_ROWS}"
# Oracle perception: imagination vs none, Where2Imagine vs uniform (warp and oracle), oracle vs warp,
# the baseline, the pull-back ablations.
ORACLE_PAIRS="imaginenav$O:no-imagination$O,uniform-oracle$O:uniform-warp$O,uniform-oracle$O:no-imagination$O,uniform-warp$O:no-imagination$O,uniform-warp-no-pullback$O:no-imagination$O,imaginenav$O:uniform-warp$O,uniform-warp$O:uniform-warp-no-pullback$O,imaginenav$O:imaginenav-no-pullback$O,imaginenav-oracle$O:uniform-oracle$O,imaginenav-oracle$O:imaginenav$O,imaginenav$O:fbe$O,fbe$O:uniform-warp$O,fbe$O:no-imagination$O,no-imagination$O:random,fbe$O:random"
# Learned perception: each row against its oracle-perception row, then the same comparisons, the
# place memory (keyframes, with the check before STOP) against the default (revisit) and FBE, and
# the pull-back ablations.
LEARNED_PAIRS="imaginenav:imaginenav$O,no-imagination:no-imagination$O,uniform-warp:uniform-warp$O,imaginenav-oracle:imaginenav-oracle$O,uniform-oracle:uniform-oracle$O,fbe:fbe$O,imaginenav:no-imagination,imaginenav:uniform-warp,uniform-warp:no-imagination,imaginenav-oracle:imaginenav,uniform-oracle:uniform-warp,imaginenav-oracle:uniform-oracle,imaginenav:fbe,imaginenav-memory-keyframes:imaginenav,imaginenav-memory-keyframes:fbe,uniform-warp:uniform-warp-no-pullback,imaginenav:imaginenav-no-pullback,uniform-warp-no-pullback:no-imagination"
PAIRS="${PAIRS:-$ORACLE_PAIRS,$LEARNED_PAIRS}"
# One llvmpipe thread per renderer: the workers already use the cores.
export LP_NUM_THREADS="${LP_NUM_THREADS:-1}"

# A fresh clone resumes from the committed rows (docs/), not from nothing.
if [[ ! -f "$OUT/results.jsonl" && -f "$DOCS/results.jsonl" ]]; then
  mkdir -p "$OUT"
  cp "$DOCS/results.jsonl" "$DOCS/run.json" "$OUT"/
  echo "[benchmark] resuming from $DOCS/results.jsonl" >&2
fi

done_methods=""
IFS=',' read -ra wanted <<< "$METHODS"
for method in "${wanted[@]}"; do
  done_methods="${done_methods:+$done_methods,}$method"
  # Pairs whose methods have both run so far (the table is rebuilt from every row of results.jsonl).
  pairs=""
  IFS=',' read -ra all_pairs <<< "$PAIRS"
  for pair in "${all_pairs[@]}"; do
    a="${pair%%:*}"; b="${pair##*:}"
    if [[ ",$done_methods," == *",$a,"* && ",$done_methods," == *",$b,"* ]]; then pairs="${pairs:+$pairs,}$pair"; fi
  done
  echo "[benchmark $(date +%H:%M:%S)] $method (rows so far: $done_methods)" >&2
  # --adopt-oracle-rows: rows committed when plain names meant the oracle's perception are its rows.
  .venv/bin/imaginenav eval --benchmark standard --methods "$done_methods" --resolution 128 128 \
    --workers "$WORKERS" ${pairs:+--pairs "$pairs"} --adopt-oracle-rows --out "$OUT"
  mkdir -p "$DOCS"
  cp "$OUT"/results.jsonl "$OUT"/table*.md "$OUT"/table*.csv "$OUT"/run.json "$DOCS"/
  cp "$OUT"/*.png "$DOCS"/ 2>/dev/null || true
done
echo "[benchmark $(date +%H:%M:%S)] done: $DOCS" >&2
