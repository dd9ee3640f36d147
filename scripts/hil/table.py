"""Prints duqim-controller's and libfranka's rehearsal figures side by side (Markdown).

Usage: python table.py OURS.json [LIBFRANKA.json]
"""

import json
import sys

if len(sys.argv) not in (2, 3):
    raise SystemExit(__doc__)
rows = [("duqim-controller (franka-rs)", r) for r in json.load(open(sys.argv[1]))]
if len(sys.argv) == 3:
    rows += [("libfranka 0.21.3 (pylibfranka)", r) for r in json.load(open(sys.argv[2]))]
print("| client | scenario | cycles | max tracking error (rad) | RMS (rad) | success rate min / mean | lost packets | result |")
print("|---|---|---|---|---|---|---|---|")
for client, r in sorted(rows, key=lambda x: (["hold", "motion", "gripper"].index(x[1]["scenario"]), x[0])):
    print(
        f"| {client} | {r['scenario']} | {r['cycles']} | {r['max_tracking_rad']:.2e} | "
        f"{r['rms_tracking_rad']:.2e} | {r['min_success_rate']:.3f} / {r['mean_success_rate']:.3f} | "
        f"{r['lost_packets']} | {'pass' if r['passed'] else 'FAIL'} |"
    )
