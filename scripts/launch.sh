#!/usr/bin/env bash
# The main job. Until the launcher of issue 7 lands (sim, controller, perception
# and planner as processes), it builds the workspace in release mode and prints
# the measured hot-path figures of the shared math.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --workspace --release --locked
cargo bench -p duqim-benches --locked -- --noplot
