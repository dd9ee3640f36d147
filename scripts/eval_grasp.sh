#!/usr/bin/env bash
# Reproduces the grasp network card's figures (models/README.md, "grasp.onnx"):
#  1. the rectangle metric on the held-out test views (the Adj-Net test split,
#     written again with this checkout's grasp labels): `duqim-perception eval-grasp`;
#  2. the planner-level check: isolated objects (`--family isolated`), each
#     cleared by the baseline policy (grasp quality only) in lockstep; the
#     first grasp must lift the object and carry it to the drop-off box.
# Writes results/grasp_eval.json and results/grasp_isolated.json.
#
#   scripts/eval_grasp.sh [--model models/grasp.onnx] [--scenes 25] [--objects 30]
#                         [--perception oracle|adjnet] [--threads 1]
#                         [--labels scene|object] [--families "orderly random"] [--tag NAME]
#
# --labels object scores against the labels from each object's own geometry
# (models/grasp_object.onnx); --tag writes results/grasp_eval-NAME.json and
# results/grasp_isolated-NAME.json instead. Test seeds: orderly 900000+,
# random 950000+, hierarchy 920000+ (never used for training or choices).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
model=models/grasp.onnx; scenes=25; objects=30; perception=oracle; threads=1
labels=scene; families="orderly random"; tag=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --model) model="$2"; shift 2 ;;
    --scenes) scenes="$2"; shift 2 ;;
    --objects) objects="$2"; shift 2 ;;
    --perception) perception="$2"; shift 2 ;;
    --threads) threads="$2"; shift 2 ;;
    --labels) labels="$2"; shift 2 ;;
    --families) families="$2"; shift 2 ;;
    --tag) tag="-$2"; shift 2 ;;
    -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
    *) echo "eval-grasp: unknown option $1" >&2; exit 2 ;;
  esac
done
cargo build --release --locked -p duqim-sim -p duqim-controller -p duqim-perception -p duqim-planner >&2
# shellcheck source=scripts/ort_env.sh
source scripts/ort_env.sh
ort_env "$root"
# The test split is written again every time (seconds), so its ground truth is this checkout's labels.
case "$labels" in scene|object) ;; *) echo "eval-grasp: --labels must be scene or object" >&2; exit 2 ;; esac
sets=()
for family in $families; do
  case "$family" in orderly) seed=900000 ;; random) seed=950000 ;; hierarchy) seed=920000 ;;
    *) echo "eval-grasp: family $family must be orderly, random or hierarchy" >&2; exit 2 ;; esac
  ./target/release/duqim-sim dataset --family "$family" --scenes "$scenes" --views 4 --seed "$seed" \
    --test-fraction 1 --out "data/test-$family" >&2
  sets+=(--data "data/test-$family")
done
mkdir -p results
./target/release/duqim-perception eval-grasp "${sets[@]}" --labels "$labels" \
  --model "$model" --threads "$threads" --json "results/grasp_eval$tag.json"

# Planner-level: one object per scene, the baseline policy, the first grasp counts.
out=runs/grasp-isolated
rm -rf "$out"
mkdir -p "$out"
for ((s = 1; s <= objects; s++)); do
  echo "eval-grasp: isolated object $s/$objects" >&2
  bash scripts/launch.sh --no-build --policy baseline --family isolated --seed "$s" --perception "$perception" \
    --grasps network --grasp-model "$model" --max-actions 3 --out "$out/seed$s" >/dev/null 2>"$out/seed$s.launch.log" || true
done
python3 - "$out" "$perception" "$model" "results/grasp_isolated$tag.json" <<'PY'
import glob, json, sys
out, perception, model, dest = sys.argv[1:]
rows = []
for path in sorted(glob.glob(f"{out}/seed*/episode-*.json")):
    e = json.load(open(path))
    grasps = [a for a in e["actions"] if a.get("kind") == "grasp"]
    first = grasps[0]["success"] if grasps else False
    rows.append({"episode": path, "first_grasp_success": bool(first), "attempts": len(grasps),
                 "cleared": e["cleared"], "objects": e["objects"]})
n = len(rows)
ok = sum(r["first_grasp_success"] for r in rows)
summary = {"model": model, "perception": perception, "episodes": n,
           "first_grasp_success_percent": 100.0 * ok / n if n else 0.0, "episodes_list": rows}
json.dump(summary, open(dest, "w"), indent=1)
print(f"isolated objects: first grasp lifted and carried {ok}/{n} ({summary['first_grasp_success_percent']:.1f} %)")
PY
