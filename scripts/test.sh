#!/usr/bin/env bash
# Runs every test of the project on a fresh machine. Installs what it needs.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! command -v cargo >/dev/null 2>&1; then
  echo "error: cargo not found; install the Rust toolchain (rustup) first" >&2
  exit 2
fi

# Unit, conformance and doc tests of every crate, and each criterion bench
# once in test mode (a smoke test: it proves the benches still run).
cargo test --workspace --all-targets --locked
cargo test --workspace --doc --locked
