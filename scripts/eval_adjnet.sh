#!/usr/bin/env bash
# Reproduces the Adj-Net card's figures (models/README.md): generates the
# held-out test split (new seeds, both families, 4 views per scene), runs
# `duqim-perception eval` on it and writes results/adjnet_eval.json.
#
#   scripts/eval_adjnet.sh [--model models/adjnet.onnx] [--scenes 25] [--threads 1]
#                          [--threshold P] [--nms IOU] [--families "orderly random"]
#                          [--json results/adjnet_eval.json]
#
# --threshold and --nms default to duqim-perception's own defaults (the
# threshold chosen on the validation split; models/README.md).
# Test seeds: orderly 900000+, random 950000+, hierarchy 920000+.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
model=models/adjnet.onnx; scenes=25; threads=1; decode=()
families="orderly random"; json=results/adjnet_eval.json
while [[ $# -gt 0 ]]; do
  case "$1" in
    --model) model="$2"; shift 2 ;;
    --scenes) scenes="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --threshold|--nms) decode+=("$1" "$2"); shift 2 ;;
    --families) families="$2"; shift 2 ;;
    --json) json="$2"; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "eval: unknown option $1" >&2; exit 2 ;;
  esac
done
cargo build --release --locked -p duqim-sim -p duqim-perception >&2
# shellcheck source=scripts/ort_env.sh
source scripts/ort_env.sh
ort_env "$root"
# Seeds far from the training ones (1000+ orderly, 3000+ hierarchy, 5000+
# random); every scene in the test split.
sets=()
for family in $families; do
  case "$family" in orderly) seed=900000 ;; random) seed=950000 ;; hierarchy) seed=920000 ;;
    *) echo "eval: family $family must be orderly, random or hierarchy" >&2; exit 2 ;; esac
  ./target/release/duqim-sim dataset --family "$family" --scenes "$scenes" --views 4 --seed "$seed" \
    --test-fraction 1 --out "data/test-$family" >&2
  sets+=(--data "data/test-$family")
done
mkdir -p "$(dirname "$json")"
./target/release/duqim-perception eval "${sets[@]}" \
  --model "$model" --threads "$threads" --json "$json" "${decode[@]}"
