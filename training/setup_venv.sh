#!/usr/bin/env bash
# Creates the project's Python venv (.venv at the repository root) with
# PyTorch for training and the onnxruntime wheel whose libonnxruntime.so the
# Rust perception process loads. Idempotent: a venv that already satisfies
# requirements.txt is left alone.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
req="$root/training/requirements.txt"
stamp="$venv/.requirements.sha256"
want="$(sha256sum "$req" | cut -d' ' -f1)"
if [[ -f "$stamp" && "$(cat "$stamp")" == "$want" ]]; then
  exit 0
fi
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --no-cache-dir --disable-pip-version-check -r "$req"
echo "$want" > "$stamp"
