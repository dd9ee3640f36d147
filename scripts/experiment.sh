#!/usr/bin/env bash
# The bin-clearing experiment (the paper's Table III, in the simulator):
# SCENES scenes × RUNS runs for each family and policy, in lockstep, with the
# chosen perception; then results/bin_clearing.md from the episodes' JSON.
#
#   scripts/experiment.sh [--scenes 10] [--runs 5] [--perception adjnet|oracle|both]
#                         [--out runs/experiment] [--seed 100] [--families "orderly random"]
#                         [--grasp-model models/grasp.onnx] [--results results/bin_clearing]
#                         [--policies "duqim baseline"] [--bin-dir DIR] [--jobs N]
#
# --jobs N runs N episodes at once, each under its own iceoryx2 prefix and
# folder (xargs -P). In lockstep the planner holds the simulator's clock, so an
# episode's file does not depend on N or on the load; only wall_seconds does.
# With N > 1 the simulator and controller of each episode sleep through each
# other's turn (launch.sh --lockstep-sleep) instead of spinning.
# --collect runs nothing: it writes the results and the table from the
# episodes under --out (scripts/ray_experiment.py ran them elsewhere).
# --bin-dir runs the episodes with the four binaries in DIR instead of building
# target/release (another commit's build, to compare two commits on the same
# seeds: `cargo build --release` there, then copy its four binaries to DIR).
# --grasp-model picks the grasp network every policy uses (models/grasp_object.onnx:
# labels from each object's own geometry, the GR-ConvNet-faithful baseline);
# --results names the folder the episodes' JSON is kept in and its table
# (DIR.md beside it). --policies lists the rows: duqim, duqim-target or
# baseline, each optionally with @MODEL.onnx for a grasp network of its own
# (its episodes are named with @<model name> after the policy).
#
# Lockstep with the planner-held clock makes every episode repeat exactly, and run
# r of a scene sets it up again with millimetre differences (`--run r`, as a
# person rebuilding it would) and gives the oracle its own noise seed. The table is written from whatever
# episodes finished; finished episodes are skipped when it is run again (an
# episode interrupted by a signal is not finished: it runs again; Ctrl-C or
# SIGTERM stops the episodes under way and exits 130, writing no table).
# Each episode's JSON is also kept, compacted, in results/bin_clearing/
# (`duqim-planner table --runs results/bin_clearing` rebuilds the table).
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
scenes=10; runs=5; perception=both; out=runs/experiment; seed=100
families="orderly random"; grasp_model=models/grasp.onnx; results=results/bin_clearing
policies="duqim baseline"; bin_dir=""; jobs=1; collect=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --scenes) scenes="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --perception) perception="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    --seed) seed="$2"; shift 2 ;;
    --families) families="$2"; shift 2 ;;
    --grasp-model) grasp_model="$2"; shift 2 ;;
    --results) results="$2"; shift 2 ;;
    --policies) policies="$2"; shift 2 ;;
    --bin-dir) bin_dir="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    --collect) collect=1; shift ;;
    -h|--help) sed -n '2,35p' "$0"; exit 0 ;;
    *) echo "experiment: unknown option $1" >&2; exit 2 ;;
  esac
done
case "$perception" in adjnet) kinds=(adjnet) ;; oracle) kinds=(oracle) ;; both) kinds=(adjnet oracle) ;;
  *) echo "experiment: --perception must be adjnet, oracle or both" >&2; exit 2 ;; esac
[[ "$jobs" =~ ^[1-9][0-9]*$ && "$jobs" -le 64 ]] || { echo "experiment: --jobs must be a whole number in 1..=64 (episodes at once)" >&2; exit 2; }
read -r -a family_list <<< "$families"
for family in "${family_list[@]}"; do
  case "$family" in orderly|random|hierarchy) ;; *) echo "experiment: family $family must be orderly, random or hierarchy" >&2; exit 2 ;; esac
done
if [[ ! -f "$grasp_model" ]]; then echo "experiment: --grasp-model $grasp_model: no such file" >&2; exit 2; fi
read -r -a policy_list <<< "$policies"
for entry in "${policy_list[@]}"; do
  case "${entry%%@*}" in duqim|duqim-target|baseline) ;; *) echo "experiment: policy ${entry%%@*} must be duqim, duqim-target or baseline" >&2; exit 2 ;; esac
  if [[ "$entry" == *@* && ! -f "${entry#*@}" ]]; then echo "experiment: grasp model ${entry#*@} (in --policies) not found" >&2; exit 2; fi
done
if [[ -z "$bin_dir" ]]; then
  cargo build --release --locked -p duqim-sim -p duqim-controller -p duqim-perception -p duqim-planner >&2 || exit 2
  bin_dir=target/release
fi
for b in duqim-sim duqim-controller duqim-perception duqim-planner; do
  if [[ ! -x "$bin_dir/$b" ]]; then echo "experiment: --bin-dir $bin_dir has no executable $b" >&2; exit 2; fi
done
total=$(( ${#kinds[@]} * ${#family_list[@]} * ${#policy_list[@]} * scenes * runs ))
# The episodes still to run, one line each, run-major: an interrupted
# experiment has every cell at (almost) the same number of runs, and the same
# command resumes it.
todo=$(mktemp); started=$(mktemp)
trap 'rm -f "$todo" "$started"' EXIT
n=0
for ((r = 0; r < runs; r++)); do
  for kind in "${kinds[@]}"; do
    for family in "${family_list[@]}"; do
      for entry in "${policy_list[@]}"; do
        policy="${entry%%@*}"; model="$grasp_model"; row="$policy"
        if [[ "$entry" == *@* ]]; then model="${entry#*@}"; row="$policy@$(basename "$model" .onnx)"; fi
        for ((s = 0; s < scenes; s++)); do
          n=$((n + 1))
          dir="$out/$kind/$family/$row/scene$((seed + s))-run$r"
          if [[ -f "$dir/done" ]]; then continue; fi
          printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$n" "$kind" "$family" "$row" "$policy" "$model" "$((seed + s))" "$r" "$dir" >> "$todo"
        done
      done
    done
  done
done
pending=$(wc -l < "$todo")
# One episode: progress (done, left, an ETA from this invocation's episodes
# so far), the launcher, its summary line, and the mark that it is done.
episode() {
  local n=$1 kind=$2 family=$3 row=$4 policy=$5 model=$6 scene=$7 r=$8 dir=$9
  local finished eta="?" sleep=()
  ((jobs > 1)) && sleep=(--lockstep-sleep)
  finished=$(find "$out" -name done -newer "$started" 2>/dev/null | wc -l)
  if ((finished > 0)); then
    eta="$(( (pending - finished) * ($(date +%s) - $(stat -c %Y "$started")) / finished / jobs / 60 )) min"
  fi
  printf 'experiment: [%d/%d] %s %s %s scene %d run %d (ETA %s)\n' "$n" "$total" "$kind" "$family" "$row" "$scene" "$r" "$eta" >&2
  bash scripts/launch.sh --bin-dir "$bin_dir" --policy "$policy" --family "$family" --seed "$scene" \
    --perception "$kind" --grasp-model "$model" --oracle-seed "$(( scene * 100 + r ))" --run "$r" --out "$dir" "${sleep[@]}" | tail -n 1 >&2
  local status=${PIPESTATUS[0]}
  # Stopped from outside (Ctrl-C or SIGTERM: 130; killed: 128 + the signal),
  # the episode did not end: left unmarked, the same command runs it again.
  # One that failed by itself (a crashed process, an unreachable pose) is
  # done and named below as without a result.
  if ((status >= 128)); then
    echo "experiment: scene $scene run $r interrupted (exit $status); not marked done" >&2
    return 0
  fi
  touch "$dir/done"
}
export -f episode
export out started pending total jobs bin_dir
# Ctrl-C or SIGTERM stops the experiment cleanly: xargs is stopped first (so
# that it starts no further episode), then each launcher under way is asked to
# stop (it stops its own processes and exits 130, so its episode stays
# unmarked and runs again next time), and no table is written from a half-run
# set. The launchers are signalled, not their processes: a process killed under
# a live launcher would end its episode as a failure, marked done.
interrupted=0
launchers=()
descendants() { local c; for c in $(ps -o pid= --ppid "$1" 2>/dev/null); do echo "$c"; descendants "$c"; done; }
on_signal() {
  ((interrupted)) && return
  interrupted=1
  echo "experiment: stopping; the episodes under way are not marked done and run again with the same command" >&2
  local p
  # Found before xargs goes: its children then belong to init, not to us.
  for p in $(descendants "$$"); do
    [[ "$(ps -o args= -p "$p" 2>/dev/null)" == *scripts/launch.sh* ]] && launchers+=("$p")
  done
  [[ -n "${runner:-}" ]] && kill -TERM "$runner" 2>/dev/null
  for p in "${launchers[@]}"; do kill -TERM "$p" 2>/dev/null; done
}
trap on_signal INT TERM
if ((!collect)); then
  # shellcheck disable=SC2016
  tr '\t' '\n' < "$todo" | xargs -d '\n' -n 9 -P "$jobs" bash -c 'episode "$@"' _ &
  runner=$!
  # `wait` returns early when a trapped signal arrives; wait again until xargs
  # has gone, then (after a signal) until the launchers have stopped.
  while kill -0 "$runner" 2>/dev/null; do wait "$runner"; done
  for p in "${launchers[@]}"; do
    while kill -0 "$p" 2>/dev/null; do sleep 0.2; done
  done
fi
if ((interrupted)); then echo "experiment: interrupted; no table written" >&2; exit 130; fi
python3 - "$out" "$results" <<'PY' || exit 2
import json, pathlib, shutil, sys
src, dst = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2])
shutil.rmtree(dst, ignore_errors=True)
dst.mkdir(parents=True)
for f in sorted(src.glob("*/*/*/*/episode-*.json")):
    kind, family, policy, run = f.relative_to(src).parts[:4]
    episode = json.loads(f.read_text())
    (dst / f"episode-{kind}-{family}-{policy}-{run}.json").write_text(json.dumps(episode, separators=(",", ":")) + "\n")
PY
# Episodes whose launcher failed (a crashed process, an unreachable pose) leave no JSON: name them.
failed=0
for d in "$out"/*/*/*/*/; do
  if [[ -f "$d/done" ]] && ! compgen -G "$d/episode-*.json" >/dev/null; then
    echo "experiment: no result (the launcher failed; logs in $d)" >&2
    failed=$((failed + 1))
  fi
done
echo "experiment: $failed episode(s) without a result; the table leaves them out" >&2
"$bin_dir/duqim-planner" table --runs "$results" --markdown "$results.md" --json "$results.json"
# The page's figures from the same table (matplotlib is in .venv: training/setup_venv.sh).
if [[ -x .venv/bin/python ]]; then
  .venv/bin/python scripts/plots.py bins --table "$results.json" --out "${results}_figures" --embed "$results.md" \
    --title "$(basename "$results")" >/dev/null || echo "experiment: the figures were not made (see above)" >&2
fi
echo "experiment: $results.md (episode JSON in $results/, logs under $out)" >&2
