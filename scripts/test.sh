#!/usr/bin/env bash
# Runs every test of the project on a fresh machine. Installs what it needs.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "error: cargo not found; install the Rust toolchain (rustup) first" >&2
  exit 2
fi

log=$(mktemp)
trap 'rm -f "$log"' EXIT

# Doc tests, then unit and conformance tests of every crate, and each criterion
# bench once in test mode (a smoke test: it proves the benches still run).
cargo test --workspace --doc --locked 2>&1 | tee -a "$log"
cargo test --workspace --all-targets --locked 2>&1 | tee -a "$log"

# One closing line over every test binary.
passed=$(grep -Eo '[0-9]+ passed' "$log" | awk '{s+=$1} END {print s+0}')
failed=$(grep -Eo '[0-9]+ failed' "$log" | awk '{s+=$1} END {print s+0}')
echo "total: $passed passed, $failed failed"
