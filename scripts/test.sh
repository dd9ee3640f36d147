#!/usr/bin/env bash
# Runs every test of the project on a fresh machine. Installs what it needs.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "error: cargo not found; install the Rust toolchain (rustup) first" >&2
  exit 2
fi

# The Python venv (about 7 GB: PyTorch's wheels bring CUDA) and one debug
# build of the workspace (about 12 GB) need room; a full disk otherwise shows
# up late, as pip's or the linker's "No space left on device".
avail_gb=$(df -Pk . | awk 'NR == 2 { print int($4 / 1048576) }')
if (( avail_gb < 20 )); then
  echo "warning: ${avail_gb} GB free under $PWD; the tests need about 20 GB (venv ~7 GB, target/ ~12 GB)." \
    "Free space (old target/ folders, clones) if a step fails with 'No space left on device'." >&2
fi

log=$(mktemp)
trap 'rm -f "$log"' EXIT

# Python side: PyTorch for training, and the onnxruntime wheel whose
# libonnxruntime.so the Rust perception process loads.
bash training/setup_venv.sh
py=.venv/bin/python
ORT_DYLIB_PATH="$(ls "$PWD"/.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* | sort | tail -1)"
export ORT_DYLIB_PATH

# Python tests (data loading, losses, model shapes, export).
(cd training && ../"$py" -m unittest discover -s tests -t . 2>&1) | tee -a "$log"

# Parity fixtures: a tiny Adj-Net and a tiny grasp network, each trained for a
# few steps on a few generated scenes and exported to ONNX; PyTorch's outputs
# for the Rust side to match.
export DUQIM_PARITY_DIR="$PWD/target/parity"
rm -rf "$DUQIM_PARITY_DIR"
mkdir -p "$DUQIM_PARITY_DIR"
cargo build --locked -p duqim-sim
./target/debug/duqim-sim dataset --family orderly --scenes 3 --views 2 --seed 42 \
  --test-fraction 0 --out "$DUQIM_PARITY_DIR/data"
(cd training && ../"$py" -m adjnet.train --data "$DUQIM_PARITY_DIR/data" --out "$DUQIM_PARITY_DIR/run" \
  --max-steps 3 --batch 2 --log-every 1 --val-split trainval --val-images 2 \
  && ../"$py" -m adjnet.export --checkpoint "$DUQIM_PARITY_DIR/run/model.pt" --out "$DUQIM_PARITY_DIR/tiny.onnx" \
  && ../"$py" -m adjnet.parity --checkpoint "$DUQIM_PARITY_DIR/run/model.pt" --data "$DUQIM_PARITY_DIR/data" \
       --images 4 --out "$DUQIM_PARITY_DIR/reference.json" --other-io "$DUQIM_PARITY_DIR/other_io.onnx" \
  && ../"$py" -m adjnet.train --data "$DUQIM_PARITY_DIR/data" --out "$DUQIM_PARITY_DIR/run-rgbd" --depth \
       --max-steps 3 --batch 2 --log-every 1 --val-split trainval --val-images 2 \
  && ../"$py" -m adjnet.export --checkpoint "$DUQIM_PARITY_DIR/run-rgbd/model.pt" \
       --out "$DUQIM_PARITY_DIR/tiny-rgbd.onnx" \
  && ../"$py" -m adjnet.parity --checkpoint "$DUQIM_PARITY_DIR/run-rgbd/model.pt" --data "$DUQIM_PARITY_DIR/data" \
       --images 4 --out "$DUQIM_PARITY_DIR/reference-rgbd.json" \
  && ../"$py" -m grasp.train --data "$DUQIM_PARITY_DIR/data" --out "$DUQIM_PARITY_DIR/grasp-run" \
       --max-steps 3 --batch 2 --log-every 1 --val-split trainval \
  && ../"$py" -m grasp.export --checkpoint "$DUQIM_PARITY_DIR/grasp-run/model.pt" \
       --out "$DUQIM_PARITY_DIR/grasp/tiny.onnx" \
  && ../"$py" -m grasp.parity --checkpoint "$DUQIM_PARITY_DIR/grasp-run/model.pt" \
       --data "$DUQIM_PARITY_DIR/data" --views 2 --out "$DUQIM_PARITY_DIR/grasp")

# Doc tests, then unit and conformance tests of every crate, and each criterion
# bench once in test mode (a smoke test: it proves the benches still run).
cargo test --workspace --doc --locked 2>&1 | tee -a "$log"
cargo test --workspace --all-targets --locked --no-fail-fast 2>&1 | tee -a "$log"

# The Ray driver on a local Ray instance: a sharded data set, two episodes
# and a failing one, with the binaries the workspace tests just built.
DUQIM_BIN_DIR=target/debug "$py" -m unittest discover -s scripts/tests -t scripts/tests -v 2>&1 | tee -a "$log"

# The fault suite: each process killed (SIGKILL, SIGTERM) or frozen at a fixed
# point of a lockstep episode; how every other process ends, and no file left.
"$py" scripts/faults.py --bin-dir target/debug 2>&1 | tee -a "$log"

# Hardware-in-the-loop rehearsal: the controller's FCI link against franka-sim
# on loopback, beside the official libfranka (its own venv, .venv-hil).
bash scripts/hil.sh 2>&1 | tee -a "$log"

# One closing line over every test binary (cargo's "N passed" and unittest's "Ran N tests").
# (grep finds nothing on a clean run: `|| true` keeps pipefail from ending the script.)
passed=$({ grep -Eo '[0-9]+ passed' "$log" || true; } | awk '{s+=$1} END {print s+0}')
py_ran=$({ grep -Eo '^Ran [0-9]+ tests?' "$log" || true; } | awk '{s+=$2} END {print s+0}')
py_failed=$({ grep -Eo '^FAILED \((failures|errors)=[0-9]+' "$log" || true; } | { grep -Eo '[0-9]+' || true; } | awk '{s+=$1} END {print s+0}')
failed=$({ grep -Eo '[0-9]+ failed' "$log" || true; } | awk '{s+=$1} END {print s+0}')
echo "total: $((passed + py_ran - py_failed)) passed, $((failed + py_failed)) failed"
