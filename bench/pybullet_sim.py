#!/usr/bin/env python3
"""The `nerfpush bench sim` scene in PyBullet, for a side-by-side figure.

Same URDFs (the Panda from example-robot-data, the cube from `nerfpush assets`), the same 240 Hz
step, table top at z = 0, friction 0.4, the arm servoed to the same ready pose; one thread, no
GUI. Prints JSON with the keys of `nerfpush bench sim --json`:

    steps_per_s        stepping with the arm holding still (median of 5 runs of 5000 steps)
    push_wall_s        the standard 5 cm cube push (IK every step), median of 5
    real_time_factor   simulated seconds of that push per wall second
    push_moved_m       how far the cube moved along the push

Run: python3 bench/pybullet_sim.py [--data data]   (needs `pip install pybullet==3.2.7 "numpy<2"`)
"""
import argparse
import json
import math
import statistics
import time
from pathlib import Path

import pybullet as p

DT = 1.0 / 240.0
READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]
FRICTION = 0.4
# The same push as `nerfpush bench sim`: contact on the cube's -x face, along +x, 5 cm, at
# half the cube's height; the same legs and speeds as panda_sim's push.rs.
CONTACT, DIRECTION, LENGTH, PUSH_Z = (0.45, 0.0), 0.0, 0.05, 0.05
STANDOFF, CLEARANCE, BACK_OFF = 0.02, 0.06, 0.02
TRAVEL_V, DESCENT_V, PUSH_V, SETTLE_S = 0.5, 0.2, 0.1, 0.25


def world(data: Path):
    p.resetSimulation()
    p.setGravity(0, 0, -9.81)
    p.setTimeStep(DT)
    p.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
    table = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=[1, 1, 0.025]), basePosition=[0.5, 0, -0.025])
    p.changeDynamics(table, -1, lateralFriction=FRICTION)
    panda = p.loadURDF(str(data / "robots/panda_description/urdf/panda_local.urdf"), useFixedBase=True, flags=p.URDF_USE_INERTIA_FROM_FILE)
    joints = {p.getJointInfo(panda, j)[1].decode(): j for j in range(p.getNumJoints(panda))}
    links = {p.getJointInfo(panda, j)[12].decode(): j for j in range(p.getNumJoints(panda))}
    arm = [joints[f"panda_joint{i}"] for i in range(1, 8)]
    for j, q in zip(arm, READY):
        p.resetJointState(panda, j, q)
    for j in range(p.getNumJoints(panda)):
        p.changeDynamics(panda, j, lateralFriction=FRICTION)
    cube_info = json.loads((data / "objects/cube/object.json").read_text())
    cube = p.loadURDF(str(data / "objects/cube" / cube_info["urdf"]), basePosition=[0.5, 0, cube_info["com_height_m"]], flags=p.URDF_USE_INERTIA_FROM_FILE)
    p.changeDynamics(cube, -1, lateralFriction=FRICTION)
    hold(panda, arm, READY)
    return panda, arm, links["panda_hand_tcp"], cube


def hold(panda, arm, q):
    p.setJointMotorControlArray(panda, arm, p.POSITION_CONTROL, targetPositions=q, forces=[200.0] * 7)


def steps_per_s(n=5000, runs=5):
    rates = []
    for _ in range(runs):
        t0 = time.perf_counter()
        for _ in range(n):
            p.stepSimulation()
        rates.append(n / (time.perf_counter() - t0))
    return statistics.median(rates)


def push(panda, arm, tcp, cube):
    """The legs of push.rs, IK every step; returns (simulated s, cube displacement along x)."""
    dx, dy = math.cos(DIRECTION), math.sin(DIRECTION)
    reach = 0.011  # the fingers' front ahead of the tcp (panda_sim measures 0.0107 m)
    back = reach + STANDOFF
    pre = (CONTACT[0] - dx * back, CONTACT[1] - dy * back, PUSH_Z)
    above = (pre[0], pre[1], PUSH_Z + CLEARANCE)
    end = (CONTACT[0] + dx * (LENGTH - reach), CONTACT[1] + dy * (LENGTH - reach), PUSH_Z)
    off = (end[0] - dx * BACK_OFF, end[1] - dy * BACK_OFF, PUSH_Z)
    up = (off[0], off[1], PUSH_Z + CLEARANCE)
    start = p.getLinkState(panda, tcp)[4]
    down = p.getQuaternionFromEuler([math.pi, 0.0, DIRECTION - math.pi / 4])
    x0 = p.getBasePositionAndOrientation(cube)[0][0]
    steps = 0
    for a, b, v in [(start, above, TRAVEL_V), (above, pre, DESCENT_V), (pre, end, PUSH_V), (end, off, PUSH_V), (off, up, DESCENT_V)]:
        n = max(1, math.ceil(math.dist(a, b) / v / DT))
        for i in range(1, n + 1):
            s = i / n
            target = [a[k] + (b[k] - a[k]) * s for k in range(3)]
            q = p.calculateInverseKinematics(panda, tcp, target, down, maxNumIterations=20)
            hold(panda, arm, q[:7])
            p.stepSimulation()
            steps += 1
    for _ in range(math.ceil(SETTLE_S / DT)):
        p.stepSimulation()
        steps += 1
    return steps * DT, p.getBasePositionAndOrientation(cube)[0][0] - x0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=Path("data"))
    a = ap.parse_args()
    p.connect(p.DIRECT)
    panda, arm, tcp, cube = world(a.data)
    for _ in range(200):
        p.stepSimulation()
    still = steps_per_s()
    walls, result = [], None
    for _ in range(5):
        panda, arm, tcp, cube = world(a.data)
        t0 = time.perf_counter()
        result = push(panda, arm, tcp, cube)
        walls.append(time.perf_counter() - t0)
    wall = statistics.median(walls)
    sim_s, moved = result
    print(json.dumps({"engine": f"pybullet {p.getAPIVersion()}", "steps_per_s": still, "push_wall_s": wall, "real_time_factor": sim_s / wall,
                      "push_sim_s": sim_s, "push_moved_m": moved, "dt_s": DT}))


if __name__ == "__main__":
    main()
