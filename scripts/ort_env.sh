# Sourced by the scripts: exports ORT_DYLIB_PATH, installing the PyPI
# onnxruntime wheel into .venv first if no libonnxruntime.so is there yet.
ort_env() {
  local root="$1" lib
  lib=$(ls "$root"/.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* 2>/dev/null | sort | tail -1)
  if [[ -z "$lib" ]]; then
    echo "installing the onnxruntime wheel into $root/.venv" >&2
    { [[ -x "$root/.venv/bin/pip" ]] || python3 -m venv "$root/.venv"; } \
      && "$root/.venv/bin/pip" install --quiet --disable-pip-version-check "onnxruntime==1.31.1" >&2 \
      || { echo "could not install onnxruntime (PyPI unreachable?)" >&2; return 1; }
    lib=$(ls "$root"/.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.* | sort | tail -1)
  fi
  export ORT_DYLIB_PATH="$lib"
}
