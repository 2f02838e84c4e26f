#!/usr/bin/env bash
# The README's evaluation table: the standard protocol (200 test episodes over 50 test houses,
# `imaginenav eval --benchmark standard`) for random, FBE and the five rows of the paper's table 2,
# with the paired comparisons that decide between rows. Resumable: the same command again skips the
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
METHODS="${METHODS:-random,fbe,no-imagination,uniform-oracle,imaginenav-oracle,uniform-warp,imaginenav,uniform-warp-no-pullback,imaginenav-no-pullback}"
# imagination vs none, Where2Imagine vs uniform (warp and oracle), oracle vs warp, the baseline
PAIRS="imaginenav:no-imagination,uniform-oracle:uniform-warp,uniform-oracle:no-imagination,uniform-warp:no-imagination,uniform-warp-no-pullback:no-imagination,imaginenav:uniform-warp,uniform-warp:uniform-warp-no-pullback,imaginenav:imaginenav-no-pullback,imaginenav-oracle:uniform-oracle,imaginenav-oracle:imaginenav,imaginenav:fbe,fbe:uniform-warp,fbe:no-imagination,no-imagination:random,fbe:random"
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
  .venv/bin/imaginenav eval --benchmark standard --methods "$done_methods" --resolution 128 128 \
    --workers "$WORKERS" ${pairs:+--pairs "$pairs"} --out "$OUT"
  mkdir -p "$DOCS"
  cp "$OUT"/results.jsonl "$OUT"/table*.md "$OUT"/table*.csv "$OUT"/run.json "$DOCS"/
  cp "$OUT"/*.png "$DOCS"/ 2>/dev/null || true
done
echo "[benchmark $(date +%H:%M:%S)] done: $DOCS" >&2
