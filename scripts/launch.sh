#!/usr/bin/env bash
# The main job: builds what is missing, starts duqim-sim, duqim-controller,
# duqim-perception and duqim-planner with one configuration file, waits for
# each to report ready, runs bin-clearing episodes and prints their figures.
# Ctrl-C, a crashed child or the end stops every process cleanly.
#
#   scripts/launch.sh [--config FILE] [--policy duqim|duqim-target|baseline] [--family orderly|random|isolated|hierarchy]
#                     [--seed N] [--episodes K] [--perception adjnet|oracle] [--realtime]
#                     [--grasps network|analytic] [--grasp-model FILE.onnx]
#                     [--out DIR] [--max-actions N] [--scene FILE.toml] [--oracle-seed N]
#                     [--run N] [--latency-frames N] [--no-build] [--bin-dir DIR]
#                     [--robot sim|fci] [--robot-ip ADDR] [--free-clock] [--lockstep-sleep]
#                     [--spin] [--no-rt] [--workcell FILE.toml] [--record]
#
# Lockstep (the default) runs with the planner holding the simulator's clock:
# simulated time stops while perception and the planner think, so the same
# scene, run and seeds give the same episode file at any load. --free-clock
# lets simulated time run on meanwhile (the arm holding), as a robot would.
# --lockstep-sleep has the simulator and the controller sleep through each
# other's turn instead of spinning: a pair then takes about one core, for
# episodes side by side (scripts/experiment.sh --jobs N); alone it is slower.
# --realtime has the simulator's loop and the controller ask for SCHED_FIFO
# (--no-rt: not) and the controller sleep until each state (--spin: busy-poll,
# only on a core of its own).
#
# --robot fci drives a real Franka (or franka-sim) over FCI instead of starting
# duqim-sim: realtime only, Adj-Net perception only, no scoring (no ground
# truth); the camera comes from CAMERA_CMD in the config, an RGB-D driver that
# answers duqim/v1/camera/request with duqim/v1/camera/frame (see
# shared/src/services.rs). The launcher refuses to start without one.
#
# --record also starts duqim-recorder, which subscribes to every service and
# leaves a Rerun recording beside each episode JSON (same name, .rrd; open it
# with `rerun FILE.rrd`). Nothing else depends on it; if it dies the episode
# goes on. Its first build takes about a quarter of an hour (the rerun crate).
#
# With --episodes K > 1 each episode's process logs are kept beside its JSON
# (<episode>.duqim-sim.log, ...); with one episode they are <out>/duqim-*.log.
#
# --latency-frames N times N frames from capture to planner decision instead
# of running an episode (forces --realtime) and prints the percentile table.
# --run N > 0 sets the same scene up again with millimetre differences (a
# repeated trial); the episode JSON then ends in -runN.
#
# Exit codes: 0 every episode ran; 1 an episode failed (planner error);
# 2 bad usage or set-up; 3 a process died or never became ready.
set -uo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"

config=config/launch.conf
args=("$@")
for ((i = 0; i < ${#args[@]}; i++)); do
  [[ "${args[$i]}" == "--config" ]] && config="${args[$((i + 1))]:-}"
done
if [[ ! -f "$config" ]]; then
  echo "launch: config file $config not found" >&2
  exit 2
fi
# shellcheck source=/dev/null
source "$config"
out="runs/launch-$(date +%Y%m%d-%H%M%S)"
build=1
bin=target/release
SCENE=""
ORACLE_SEED=""
RUN=0
LATENCY_FRAMES=0
FREE_CLOCK=0
LOCKSTEP_SLEEP=0
SPIN=0
RT=1
RECORD=0
while [[ $# -gt 0 ]]; do
  case "$1" in
    --config) shift 2 ;;
    --policy) POLICY="$2"; shift 2 ;;
    --family) FAMILY="$2"; shift 2 ;;
    --seed) SEED="$2"; shift 2 ;;
    --episodes) EPISODES="$2"; shift 2 ;;
    --perception) PERCEPTION="$2"; shift 2 ;;
    --grasps) GRASPS="$2"; shift 2 ;;
    --grasp-model) GRASP_MODEL="$2"; shift 2 ;;
    --realtime) REALTIME=1; shift ;;
    --out) out="$2"; shift 2 ;;
    --max-actions) MAX_ACTIONS="$2"; shift 2 ;;
    --oracle-seed) ORACLE_SEED="$2"; shift 2 ;;
    --run) RUN="$2"; shift 2 ;;
    --latency-frames) LATENCY_FRAMES="$2"; REALTIME=1; shift 2 ;;
    --scene) SCENE="$2"; shift 2 ;;
    --workcell) WORKCELL="$2"; shift 2 ;;
    --bin-dir) bin="$2"; build=0; shift 2 ;;
    --no-build) build=0; shift ;;
    --robot) ROBOT="$2"; shift 2 ;;
    --robot-ip) ROBOT_IP="$2"; shift 2 ;;
    --free-clock) FREE_CLOCK=1; shift ;;
    --lockstep-sleep) LOCKSTEP_SLEEP=1; shift ;;
    --spin) SPIN=1; shift ;;
    --no-rt) RT=0; shift ;;
    --record) RECORD=1; shift ;;
    -h|--help) sed -n '2,42p' "$0"; exit 0 ;;
    *) echo "launch: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
case "$POLICY" in duqim|duqim-target|baseline) ;; *) echo "launch: --policy must be duqim, duqim-target or baseline" >&2; exit 2 ;; esac
case "$FAMILY" in orderly|random|isolated|hierarchy) ;; *) echo "launch: --family must be orderly, random, isolated or hierarchy" >&2; exit 2 ;; esac
case "$PERCEPTION" in adjnet|oracle) ;; *) echo "launch: --perception must be adjnet or oracle" >&2; exit 2 ;; esac
case "$GRASPS" in network|analytic) ;; *) echo "launch: --grasps must be network or analytic" >&2; exit 2 ;; esac
ROBOT="${ROBOT:-sim}"
case "$ROBOT" in
  sim) ;;
  fci)
    [[ "$PERCEPTION" == adjnet ]] || { echo "launch: --robot fci needs --perception adjnet (the oracle reads simulator ground truth)" >&2; exit 2; }
    [[ -n "${ROBOT_IP:-}" ]] || { echo "launch: --robot fci needs --robot-ip ADDR (or ROBOT_IP in the config)" >&2; exit 2; }
    [[ -n "${CAMERA_CMD:-}" ]] || { echo "launch: --robot fci needs a camera: set CAMERA_CMD in $config to an RGB-D driver publishing duqim/v1/camera/frame (the simulator's camera is not used with a real robot)" >&2; exit 2; }
    [[ -z "$SCENE" ]] || { echo "launch: --scene is for the simulator only" >&2; exit 2; }
    REALTIME=1 ;;
  *) echo "launch: --robot must be sim or fci" >&2; exit 2 ;;
esac
[[ "$SEED" =~ ^[0-9]+$ && "$EPISODES" =~ ^[1-9][0-9]*$ && "$RUN" =~ ^[0-9]+$ && "$LATENCY_FRAMES" =~ ^[0-9]+$ ]] || { echo "launch: --seed, --episodes, --run and --latency-frames must be whole numbers" >&2; exit 2; }
# The planner's settings, checked before anything starts (bad usage: exit 2).
in_range() { # name value min max
  awk -v v="$2" -v lo="$3" -v hi="$4" 'BEGIN { exit !(v ~ /^[0-9]*\.?[0-9]+([eE][-+]?[0-9]+)?$/ && v + 0 >= lo && v + 0 <= hi) }' \
    || { echo "launch: $1 = $2 must be a number in [$3, $4]" >&2; exit 2; }
}
in_range H_TH "$H_TH" 0 0.6931
in_range SAFE_THRESHOLD "$SAFE_THRESHOLD" 0 1
PUSH_BELOW="${PUSH_BELOW:-0}"
in_range PUSH_BELOW "$PUSH_BELOW" 0 1
in_range READY_TIMEOUT "$READY_TIMEOUT" 1 86400
in_range REPLY_TIMEOUT "$REPLY_TIMEOUT" 1 86400
[[ "$MAX_VIEWS" =~ ^[0-9]+$ && "$MAX_ACTIONS" =~ ^[1-9][0-9]*$ ]] || { echo "launch: MAX_VIEWS and MAX_ACTIONS must be whole numbers (MAX_ACTIONS at least 1)" >&2; exit 2; }
WORKCELL="${WORKCELL:-config/workcell.toml}"
[[ -f "$WORKCELL" ]] || { echo "launch: workcell description $WORKCELL not found (--workcell FILE, or WORKCELL in $config)" >&2; exit 2; }
if [[ "$GRASPS" == network && ! -f "$GRASP_MODEL" ]]; then echo "launch: grasp model $GRASP_MODEL not found (--grasp-model)" >&2; exit 2; fi

# Set-up: release binaries, and ONNX Runtime from the PyPI wheel.
if [[ $build == 1 ]]; then
  cargo build --release --locked -p duqim-sim -p duqim-controller -p duqim-perception -p duqim-planner >&2 \
    || { echo "launch: build failed" >&2; exit 2; }
  if [[ $RECORD == 1 ]]; then
    cargo build --release --locked -p duqim-recorder >&2 || { echo "launch: building duqim-recorder failed" >&2; exit 2; }
  fi
fi
if [[ $RECORD == 1 && ! -x "$bin/duqim-recorder" ]]; then
  echo "launch: --record needs $bin/duqim-recorder (run without --no-build, or cargo build --release -p duqim-recorder)" >&2
  exit 2
fi
for b in duqim-sim duqim-controller duqim-perception duqim-planner; do
  [[ "$ROBOT" == fci && "$b" == duqim-sim ]] && continue
  [[ -x "$bin/$b" ]] || { echo "launch: $bin/$b missing (run without --no-build)" >&2; exit 2; }
done
if [[ "$PERCEPTION" == adjnet ]]; then
  # shellcheck source=scripts/ort_env.sh
  source scripts/ort_env.sh
  ort_env "$root" || exit 2
  [[ -f "$MODEL" ]] || { echo "launch: model $MODEL not found" >&2; exit 2; }
fi

iox_files() {
  { ls /dev/shm 2>/dev/null | grep "^iox2_" | grep -v "global_mgmt$"; ls /tmp/iceoryx2/services /tmp/iceoryx2/nodes 2>/dev/null | grep -v ":$" | grep .; } | wc -l
}
before=$(iox_files)
mkdir -p "$out"
pids=()
names=()
planner=""
recorder=""
# Every child asks for SIGTERM when this script dies, even by SIGKILL
# (duqim_shared::services::node reads this), so none is orphaned.
export DUQIM_PARENT_PID=$$
stop_all() {
  local all=("${pids[@]}")
  [[ -n "$planner" ]] && all+=("$planner")
  [[ -n "$recorder" ]] && all+=("$recorder")
  # The planner first: a stop must end motion while the controller still runs.
  [[ -n "$planner" ]] && kill -TERM "$planner" 2>/dev/null
  for p in "${all[@]}"; do kill -TERM "$p" 2>/dev/null; done
  for _ in $(seq 50); do
    alive=0
    for p in "${all[@]}"; do running "$p" && alive=1; done
    [[ $alive == 0 ]] && break
    sleep 0.1
  done
  for p in "${all[@]}"; do kill -KILL "$p" 2>/dev/null; done
  wait 2>/dev/null
  pids=()
  names=()
  planner=""
  recorder=""
}

# The recorder, told to stop, writes what it still holds and exits; it may
# take a few seconds with frames queued. A recorder that died is reported,
# not fatal.
stop_recorder() {
  [[ -n "$recorder" ]] || return 0
  if running "$recorder"; then
    kill -TERM "$recorder" 2>/dev/null
    for _ in $(seq 300); do running "$recorder" || break; sleep 0.1; done
    running "$recorder" && { echo "launch: duqim-recorder did not finish its recording in 30 s; killing it" >&2; kill -KILL "$recorder" 2>/dev/null; }
  fi
  wait "$recorder" 2>/dev/null
  local rc=$?
  [[ $rc == 0 ]] || echo "launch: duqim-recorder exited with code $rc; see $out/duqim-recorder.log" >&2
  recorder=""
}
trap 'stop_all; echo "launch: interrupted" >&2; exit 130' INT TERM
trap 'stop_all' EXIT

# Alive and not a zombie (a crashed child stays a zombie until reaped).
running() { kill -0 "$1" 2>/dev/null && ! grep -q ') Z ' "/proc/$1/stat" 2>/dev/null; }

start() { # name logfile command...
  local name="$1" log="$2"
  shift 2
  "$@" >"$log" 2>&1 &
  pids+=($!)
  names+=("$name")
  echo "launch: started $name (pid $!)" >&2
}

# Returns 2 when a process refused its set-up (it exited 2: a bad option or
# file, named in its log), else 3 (a process died or never became ready).
wait_ready() { # name logfile
  local name="$1" log="$2" t=0
  while ! grep -q "ready" "$log" 2>/dev/null; do
    local k code
    for k in "${!pids[@]}"; do
      if ! running "${pids[$k]}"; then
        wait "${pids[$k]}" 2>/dev/null
        code=$?
        echo "launch: ${names[$k]} exited (code $code) before $name was ready; its log:" >&2
        tail -n 20 "$out/${names[$k]}.log" >&2
        ((code == 2)) && return 2
        return 3
      fi
    done
    sleep 0.1
    t=$((t + 1))
    if ((t > READY_TIMEOUT * 10)); then
      echo "launch: $name not ready after $READY_TIMEOUT s (log: $log)" >&2
      return 3
    fi
  done
}

status=0
clock=(--planner-clock); ctl_clock=(--lockstep); planner_clock=(--planner-clock)
if [[ "$FREE_CLOCK" == 1 ]]; then clock=(); planner_clock=(); fi
if [[ "$LOCKSTEP_SLEEP" == 1 ]]; then clock+=(--lockstep-sleep); ctl_clock+=(--lockstep-sleep); fi
# Realtime: the simulator's loop and the controller ask for SCHED_FIFO (70,
# 80; --no-rt: neither) and say so in their logs when the system refuses; the
# controller sleeps until each state's event (--spin: busy-polls, for a core
# of its own).
if [[ "$REALTIME" == 1 ]]; then
  clock=(--realtime); ctl_clock=(); planner_clock=()
  [[ "$RT" == 1 ]] && { clock+=(--rt); ctl_clock+=(--rt); }
  [[ "$SPIN" == 1 ]] && ctl_clock+=(--spin)
fi
clock_name=$([[ $REALTIME == 1 ]] && echo realtime || { [[ $FREE_CLOCK == 1 ]] && echo lockstep-free || echo lockstep-planner; })
for ((k = 0; k < EPISODES; k++)); do
  seed=$((SEED + k))
  prefix="launch-$$-$k/"
  ep="$out/episode-$POLICY-$FAMILY-$seed$([[ $RUN -gt 0 ]] && echo "-run$RUN").json"
  echo "launch: episode $((k + 1))/$EPISODES: $POLICY, $FAMILY scene $seed, $PERCEPTION perception, $clock_name" >&2
  # Every line the four processes log carries this stamp (duqim_shared::logging).
  scene_name="scene$seed"; [[ -n "$SCENE" ]] && scene_name="$(basename "$SCENE" .toml)"
  export DUQIM_EPISODE="$PERCEPTION-$FAMILY-$POLICY-$scene_name-run$RUN"
  scene=(--family "$FAMILY" --seed "$seed" --run "$RUN")
  [[ -n "$SCENE" ]] && scene=(--scene "$SCENE" --run "$RUN")
  unscored=()
  if [[ $RECORD == 1 ]]; then
    # Started first, so that it sees every message; not one of the
    # processes whose death stops the episode.
    "$bin/duqim-recorder" run --prefix "$prefix" --out "${ep%.json}.rrd" >"$out/duqim-recorder.log" 2>&1 &
    recorder=$!
    echo "launch: started duqim-recorder (pid $recorder)" >&2
    t=0
    while ! grep -q "ready" "$out/duqim-recorder.log" 2>/dev/null; do
      if ! running "$recorder"; then
        wait "$recorder"; code=$?
        echo "launch: duqim-recorder exited (code $code) before it was ready; its log:" >&2
        tail -n 20 "$out/duqim-recorder.log" >&2
        recorder=""
        status=$([[ $code == 2 ]] && echo 2 || echo 3)
        break 2
      fi
      sleep 0.1; t=$((t + 1))
      ((t > READY_TIMEOUT * 10)) && { echo "launch: duqim-recorder not ready after $READY_TIMEOUT s" >&2; status=3; break 2; }
    done
  fi
  if [[ "$ROBOT" == sim ]]; then
    start duqim-sim "$out/duqim-sim.log" "$bin/duqim-sim" run "${scene[@]}" "${clock[@]}" \
      --camera-period 0 --width "$CAMERA_WIDTH" --height "$CAMERA_HEIGHT" --prefix "$prefix" --workcell "$WORKCELL"
    wait_ready duqim-sim "$out/duqim-sim.log" || { status=$?; break; }
    start duqim-controller "$out/duqim-controller.log" "$bin/duqim-controller" run --robot sim --prefix "$prefix" "${ctl_clock[@]}"
  else
    # A real robot: the controller republishes its states; a driver gives frames.
    start duqim-controller "$out/duqim-controller.log" "$bin/duqim-controller" run --robot fci \
      --robot-ip "$ROBOT_IP" --prefix "$prefix" --rt
    # shellcheck disable=SC2086
    start camera "$out/camera.log" $CAMERA_CMD --prefix "$prefix"
    unscored=(--unscored)
  fi
  wait_ready duqim-controller "$out/duqim-controller.log" || { status=$?; break; }
  if [[ "$PERCEPTION" == adjnet ]]; then
    start duqim-perception "$out/duqim-perception.log" "$bin/duqim-perception" run --backend adjnet \
      --model "$MODEL" --threshold "$OBJECT_THRESHOLD" --nms "$OBJECT_NMS" \
      --grasps "$GRASPS" --grasp-model "$GRASP_MODEL" --prefix "$prefix" --workcell "$WORKCELL"
  else
    # shellcheck disable=SC2086
    start duqim-perception "$out/duqim-perception.log" "$bin/duqim-perception" run --backend oracle \
      $ORACLE_NOISE --oracle-seed "${ORACLE_SEED:-$seed}" \
      --grasps "$GRASPS" --grasp-model "$GRASP_MODEL" --prefix "$prefix" --workcell "$WORKCELL"
  fi
  wait_ready duqim-perception "$out/duqim-perception.log" || { status=$?; break; }
  if ((LATENCY_FRAMES > 0)); then
    "$bin/duqim-planner" latency --policy "$POLICY" --prefix "$prefix" --frames "$LATENCY_FRAMES" \
      --timeout "$REPLY_TIMEOUT" --workcell "$WORKCELL" >"$out/duqim-planner.out" 2>"$out/duqim-planner.log" &
  else
    "$bin/duqim-planner" run --policy "$POLICY" --prefix "$prefix" --h-th "$H_TH" \
      --safe-threshold "$SAFE_THRESHOLD" --max-views "$MAX_VIEWS" --push-below "$PUSH_BELOW" --max-actions "$MAX_ACTIONS" \
      --timeout "$REPLY_TIMEOUT" --workcell "$WORKCELL" --json "$ep" --label "family=$FAMILY" --label "seed=$seed" \
      --label "perception=$PERCEPTION" \
      --label "grasp_model=$(basename "$GRASP_MODEL")" --label "clock=$clock_name" --label "host=$(hostname)" \
      "${unscored[@]}" "${planner_clock[@]}" >"$out/duqim-planner.out" 2>"$out/duqim-planner.log" &
  fi
  planner=$!
  while running "$planner"; do
    for k2 in "${!pids[@]}"; do
      if ! running "${pids[$k2]}"; then
        echo "launch: ${names[$k2]} died during the episode; stopping everything. Its log:" >&2
        tail -n 20 "$out/${names[$k2]}.log" >&2
        stop_all
        exit 3
      fi
    done
    sleep 0.2
  done
  wait "$planner"
  rc=$?
  planner=""
  cat "$out/duqim-planner.out"
  stop_recorder
  stop_all
  if ((EPISODES > 1)); then
    for f in "$out"/duqim-*.log "$out/camera.log"; do
      [[ -f "$f" ]] && mv "$f" "${ep%.json}.$(basename "$f")"
    done
  fi
  if [[ $rc != 0 ]]; then
    echo "launch: the planner failed (exit $rc); log:" >&2
    tail -n 20 "$out/duqim-planner.log" >&2
    status=1
  fi
done
# Children first: after a failed start some still run, and their files are
# theirs, not stale.
stop_all
after=$(iox_files)
if ((after > before)); then
  echo "launch: warning: $((after - before)) more iceoryx2 files than at the start (another run, or stale shared memory)" >&2
fi
echo "launch: logs and episode JSON in $out" >&2
exit $status
