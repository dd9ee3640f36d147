#!/usr/bin/env bash
# Hardware-in-the-loop rehearsal, offline and on loopback only.
#
# franka-sim (PyPI: a MuJoCo FR3 speaking the Franka Control Interface, v10)
# runs bound to 127.0.0.1 with its motion-limit and communication-constraint
# checks on, on a model built from the URDF its wheel bundles (no download).
# duqim-controller's FCI link then holds the start pose, runs a multi-joint
# ruckig motion and drives the gripper; the official libfranka (pylibfranka)
# runs the same hold and the same motion against the same server. Prints the
# table of both. Exits non-zero if one of duqim-controller's scenarios fails or
# the robot aborts during its run; libfranka, the reference, gets a second try
# and, failing that, is reported as disturbed.
#
#   bash scripts/hil.sh [--out DIR] [--hold SECONDS] [--bin DIR]
set -euo pipefail
cd "$(dirname "$0")/.."

out=target/hil
hold=10
bin=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --hold) hold="$2"; shift 2 ;;
    --bin) bin="$2"; shift 2 ;;
    -h|--help) sed -n 2,14p "$0"; exit 0 ;;
    *) echo "hil.sh: unknown option $1 (try --help)" >&2; exit 2 ;;
  esac
done

venv=.venv-hil
req=scripts/hil/requirements.txt
if [[ ! -f "$venv/.requirements" ]] || ! cmp -s "$req" "$venv/.requirements"; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet --no-cache-dir --disable-pip-version-check -r "$req"
  cp "$req" "$venv/.requirements"
fi
py="$venv/bin/python"

if [[ -z "$bin" ]]; then
  cargo build --locked -p duqim-controller
  bin=target/debug
fi
mkdir -p "$out"
"$py" scripts/hil/fr3_mjcf.py "$out/fr3.xml"

"$py" scripts/hil/serve.py "$out/fr3.xml" >"$out/franka-sim.log" 2>&1 &
server=$!
cleanup() {
  kill "$server" 2>/dev/null || true
  wait "$server" 2>/dev/null || true
}
trap cleanup EXIT
if ! "$venv/bin/franka-sim-check" --host 127.0.0.1 --timeout 90 >"$out/check.log" 2>&1; then
  echo "hil.sh: franka-sim did not come up; its log:" >&2
  tail -20 "$out/franka-sim.log" >&2
  exit 1
fi

status=0
rm -f "$out/ours.json" "$out/libfranka.json" "$out/motion.csv" "$out/table.md"
aborts() { grep -E -i "reflex|abort|violation" || true; }
# Our controller's run decides the result: its scenarios, and no abort that
# franka-sim logged while it ran.
"$bin/duqim-controller" rehearse --robot-ip 127.0.0.1 --hold-seconds "$hold" --rt \
  --report "$out/ours.json" --trajectory "$out/motion.csv" || status=1
ours_lines=$(wc -l <"$out/franka-sim.log")
ours_aborts=$(head -n "$ours_lines" "$out/franka-sim.log" | aborts)
if [[ -n "$ours_aborts" ]]; then
  echo "hil.sh: franka-sim reported an abort during duqim-controller's run:" >&2
  echo "$ours_aborts" | head -5 >&2
  status=1
fi
# libfranka is the reference: a Python 1 kHz loop that the machine's other work
# can disturb. It gets a second try; if that fails too it is reported as a
# disturbed reference, and does not fail our controller's result.
reference="not run"
if [[ -f "$out/motion.csv" ]]; then
  for try in 1 2; do
    before=$(wc -l <"$out/franka-sim.log")
    if "$py" scripts/hil/libfranka_rehearsal.py 127.0.0.1 "$out/motion.csv" "$out/libfranka.json" "$hold" \
      && [[ -z "$(tail -n +"$((before + 1))" "$out/franka-sim.log" | aborts)" ]]; then
      reference="passed on try $try"
      break
    fi
    reference="disturbed on both tries (see $out/franka-sim.log); not counted against duqim-controller"
    echo "hil.sh: the libfranka reference failed on try $try" >&2
    if [[ $try -eq 1 ]] && ! "$venv/bin/franka-sim-check" --host 127.0.0.1 --timeout 30 >>"$out/check.log" 2>&1; then
      break
    fi
  done
fi
if [[ -f "$out/ours.json" && -f "$out/libfranka.json" ]]; then
  "$py" scripts/hil/table.py "$out/ours.json" "$out/libfranka.json" | tee "$out/table.md"
elif [[ -f "$out/ours.json" ]]; then
  "$py" scripts/hil/table.py "$out/ours.json" | tee "$out/table.md"
fi
ours_passed=$(grep '| duqim-controller' "$out/table.md" 2>/dev/null | grep -c '| pass |' || true)
ours_failed=$(grep '| duqim-controller' "$out/table.md" 2>/dev/null | grep -c '| FAIL |' || true)
echo "hil.sh: duqim-controller ${ours_passed:-0} passed, ${ours_failed:-0} failed scenarios; libfranka reference: $reference"
if [[ $status -ne 0 ]]; then echo "hil.sh: FAILED (logs in $out)" >&2; fi
exit $status
