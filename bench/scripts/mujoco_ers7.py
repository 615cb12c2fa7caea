"""The ERS-7's body in MuJoCo, for `gaitfarm bench mujoco`: the same model (written by gaitfarm
from robot/src/ers7.rs), the same joint targets every 8 ms motor frame, the same time step,
timed in CPU seconds. Not part of CI: it needs `pip install mujoco`.

Usage: python3 mujoco_ers7.py MODEL.xml SECONDS STEPS_PER_FRAME -> one JSON line on standard output.
"""

import json
import math
import sys
import time

import mujoco

MOTOR_FRAME_S = 0.008
STEP_S = 0.448
# Trot: front left with hind right, then the other pair (the order of robot/src/ers7.rs's Leg::ALL).
PHASES = [0.0, 0.5, 0.5, 0.0]


def targets(t):
    """The 14 joint targets at time t; the same formula as src/bench/mujoco.rs's `targets`."""
    out = []
    for phase in PHASES:
        s = math.sin(2.0 * math.pi * (t / STEP_S + phase))
        out += [0.15 + 0.3 * s, 0.15, 0.7 + 0.35 * max(s, 0.0)]
    out += [0.0, 0.3 * math.sin(2.0 * math.pi * t / 2.0)]
    return out


def main():
    path, seconds, substeps = sys.argv[1], float(sys.argv[2]), int(sys.argv[3])
    model = mujoco.MjModel.from_xml_path(path)
    model.opt.timestep = MOTOR_FRAME_S / substeps
    data = mujoco.MjData(model)
    frames = round(seconds / MOTOR_FRAME_S)
    start = time.process_time()
    heights = 0.0
    for frame in range(frames):
        data.ctrl[:] = targets(frame * MOTOR_FRAME_S)
        for _ in range(substeps):
            mujoco.mj_step(model, data)
        heights += data.qpos[2]
    cpu = time.process_time() - start
    simulated = frames * MOTOR_FRAME_S
    print(json.dumps({
        "mujoco": mujoco.__version__,
        "simulated_s": simulated,
        "cpu_s": cpu,
        "mean_torso_height_mm": 1000.0 * heights / frames,
    }))


if __name__ == "__main__":
    main()
