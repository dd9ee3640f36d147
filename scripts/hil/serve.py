"""Runs franka-sim on loopback only, with the robot's limit and communication checks on.

franka-sim's own CLI binds every interface; this binds 127.0.0.1. The grasp
scenario needs something to close on: a virtual 30 mm object sits between
the fingers. Stops on SIGTERM or SIGINT.

Usage: python serve.py MJCF
"""

import logging
import os
import signal
import sys

if len(sys.argv) != 2:
    raise SystemExit(__doc__)
os.environ["FR3_MJCF"] = sys.argv[1]

from franka_sim.franka_sim_server import FrankaSimServer  # noqa: E402

logging.basicConfig(level=logging.WARNING, format="franka-sim: %(levelname)s %(message)s")
server = FrankaSimServer(
    host="127.0.0.1",
    enable_vis=False,
    enable_gripper=True,
    gripper_object_width=0.03,
    enforce_comm_constraints=True,
    enforce_motion_limits=True,
)


def stop(signum, frame):
    raise KeyboardInterrupt


signal.signal(signal.SIGTERM, stop)
try:
    server.start()
except KeyboardInterrupt:
    pass
finally:
    server.stop()
