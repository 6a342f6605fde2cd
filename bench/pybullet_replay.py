#!/usr/bin/env python3
"""Recorded pushes in rapier and in PyBullet, side by side: how often each engine tips the object.

For each object, `nerfpush bench replay --json` carries out the first N recorded pushes of a
collection again in rapier, each from rest (the object at the push's recorded start pose, the arm
at its ready pose), and reports every push's finger path: the waypoints and hand yaw panda_sim's
push.rs computed. This script carries out the same paths in PyBullet 3.2.7 (the report's
simulator): the same URDFs (the Panda from example-robot-data with its fingers closed, the object
with the convex parts `nerfpush assets` wrote), the same 240 Hz step, legs, speeds, settle time
and tip rule (lifted > 5 mm or tilted > 0.1 rad while pushed; on the way down it is a squeeze).

Friction: Bullet multiplies the two bodies' friction coefficients, so the object gets 0.4 and the
table and the arm 1.0, which gives 0.4 object-to-table and object-to-finger as in rapier. The tool
points its x axis along the push's hand yaw (push.rs's `hand_yaw`), as panda_sim holds it.

Prints a table (or JSON with --json): per object the pushes, each engine's tip rate, the pushes
only one engine tipped, the final-pose difference (median and p90, mm) where neither tipped,
and each engine's wall time per push.

Run (after `nerfpush collect` made the bags):
    python3 bench/pybullet_replay.py --objects cube,clamp,link6,link7 --limit 300
(needs `pip install -r bench/requirements.txt`; `--nerfpush` names the binary, `--data` the assets.)
"""
import argparse
import json
import math
import statistics
import subprocess
import time
from pathlib import Path

import pybullet as p

DT = 1.0 / 240.0
READY = [0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4]
OBJECT_FRICTION, OTHER_FRICTION = 0.4, 1.0
TRAVEL_V, DESCENT_V, PUSH_V, TURN_V, SETTLE_S = 0.5, 0.2, 0.1, 2.0, 0.25
LIFT_LIMIT_M, TILT_LIMIT_RAD = 0.005, 0.1
TABLE_X, TABLE_Y = (0.0, 1.0), (-0.5, 0.5)


class Scene:
    """The Panda, the table and one object, loaded once; every push starts from a saved state."""

    def __init__(self, data: Path, obj: str):
        p.resetSimulation()
        p.setGravity(0, 0, -9.81)
        p.setTimeStep(DT)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
        half = [(TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2, 0.025]
        centre = [TABLE_X[0] + half[0], TABLE_Y[0] + half[1], -0.025]
        self.table = p.createMultiBody(0, p.createCollisionShape(p.GEOM_BOX, halfExtents=half), basePosition=centre)
        p.changeDynamics(self.table, -1, lateralFriction=OTHER_FRICTION)
        self.panda = p.loadURDF(str(data / "robots/panda_description/urdf/panda_local.urdf"), useFixedBase=True,
                                flags=p.URDF_USE_INERTIA_FROM_FILE)
        n = p.getNumJoints(self.panda)
        joints = {p.getJointInfo(self.panda, j)[1].decode(): j for j in range(n)}
        links = {p.getJointInfo(self.panda, j)[12].decode(): j for j in range(n)}
        self.arm = [joints[f"panda_joint{i}"] for i in range(1, 8)]
        self.fingers = [joints[f"panda_finger_joint{i}"] for i in (1, 2)]
        self.movable = [j for j in range(n) if p.getJointInfo(self.panda, j)[2] != p.JOINT_FIXED]
        self.tcp = links["panda_hand_tcp"]
        for j in range(-1, n):
            p.changeDynamics(self.panda, j, lateralFriction=OTHER_FRICTION)
        info = json.loads((data / "objects" / obj / "object.json").read_text())
        self.com_h = info["com_height_m"]
        self.obj = p.loadURDF(str(data / "objects" / obj / info["urdf"]), basePosition=[0.5, 0, self.com_h],
                              flags=p.URDF_USE_INERTIA_FROM_FILE)
        p.changeDynamics(self.obj, -1, lateralFriction=OBJECT_FRICTION)
        # Bullet's base frame is the inertial frame, turned to the inertia's principal axes (the
        # URDFs give full inertia tensors): poses in and out go through the link frame, which is
        # the object frame.
        d = p.getDynamicsInfo(self.obj, -1)
        self.inertial = (d[3], d[4])
        for j, q in zip(self.arm, READY):
            p.resetJointState(self.panda, j, q)
        for j in self.fingers:
            p.resetJointState(self.panda, j, 0.0)
        self.hold(READY)
        self.state = p.saveState()

    def hold(self, q):
        p.setJointMotorControlArray(self.panda, self.arm, p.POSITION_CONTROL, targetPositions=q, forces=[200.0] * 7)
        p.setJointMotorControlArray(self.panda, self.fingers, p.POSITION_CONTROL, targetPositions=[0.0, 0.0], forces=[100.0] * 2)

    def reset(self, pose):
        p.restoreState(self.state)
        x, y, th = pose
        pos, orn = p.multiplyTransforms([x, y, self.com_h], p.getQuaternionFromEuler([0, 0, th]), *self.inertial)
        p.resetBasePositionAndOrientation(self.obj, pos, orn)
        p.resetBaseVelocity(self.obj, [0, 0, 0], [0, 0, 0])
        self.hold(READY)

    def object_pose(self):
        pos, orn = p.multiplyTransforms(*p.getBasePositionAndOrientation(self.obj), *p.invertTransform(*self.inertial))
        m = p.getMatrixFromQuaternion(orn)
        tilt = math.acos(max(-1.0, min(1.0, m[8])))
        return pos, p.getEulerFromQuaternion(orn)[2], tilt

    def tip(self):
        s = p.getLinkState(self.panda, self.tcp, computeForwardKinematics=True)
        return list(s[4]), p.getEulerFromQuaternion(s[5])[2]


def wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def push(scene: Scene, rec):
    """Carries out one recorded push's finger path; returns (outcome, final pose)."""
    scene.reset(rec["before"])
    for _ in range(int(round(0.5 / DT))):
        p.stepSimulation()
    # Bullet keeps convex shapes a collision margin (about 1 mm) apart, so the object rests that
    # much higher than its URDF's resting height: lifts are measured from where it settled.
    rest_z = scene.object_pose()[0][2]
    above, pre, end, back, up = rec["waypoints"]
    start, yaw0 = scene.tip()
    yaw1 = rec["hand_yaw"]
    turn = wrap(yaw1 - yaw0)
    risen = [start[0], start[1], max(start[2], above[2])]
    legs = [("rise", start, risen, DESCENT_V), ("travel", risen, above, TRAVEL_V), ("descend", above, pre, DESCENT_V),
            ("push", pre, end, PUSH_V), ("retract", end, back, PUSH_V), ("retract", back, up, DESCENT_V)]
    contact = squeezed = tilted = off_table = False
    yaw = yaw0
    for phase, a, b, v in legs:
        dist = math.dist(a, b)
        duration = max(dist / v, abs(turn) / TURN_V) if phase == "travel" else dist / v
        if duration == 0.0:
            continue
        n = max(1, math.ceil(duration / DT))
        for i in range(1, n + 1):
            s = i / n
            if phase == "travel":
                yaw = yaw0 + turn * s
            target = [a[k] + (b[k] - a[k]) * s for k in range(3)]
            orn = p.getQuaternionFromEuler([math.pi, 0.0, yaw])
            q = p.calculateInverseKinematics(scene.panda, scene.tcp, target, orn, maxNumIterations=20)
            arm_q = [q[scene.movable.index(j)] for j in scene.arm]
            scene.hold(arm_q)
            p.stepSimulation()
            touching = len(p.getContactPoints(scene.panda, scene.obj)) > 0
            down = phase in ("rise", "travel", "descend")
            if down and touching:
                squeezed = True
            if phase == "push":
                contact |= touching
            pos, _, tilt = scene.object_pose()
            if pos[2] > rest_z + LIFT_LIMIT_M or tilt > TILT_LIMIT_RAD:
                if down:
                    squeezed = True
                else:
                    tilted = True
            if pos[2] < rest_z - 0.02 or not (TABLE_X[0] <= pos[0] <= TABLE_X[1] and TABLE_Y[0] <= pos[1] <= TABLE_Y[1]):
                off_table = True
    for _ in range(math.ceil(SETTLE_S / DT)):
        p.stepSimulation()
    pos, th, _ = scene.object_pose()
    outcome = ("off_table" if off_table else "squeezed" if squeezed else "tilted" if tilted
               else "no_contact" if not contact else "ok")
    return outcome, [pos[0], pos[1], th]


def pct(values, q):
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(q * len(v)))]


def compare(obj, rapier, data):
    scene = Scene(data, obj)
    rows = [r for r in rapier["pushes"] if all(math.isfinite(c) for w in r["waypoints"] for c in w)]
    t0 = time.perf_counter()
    bullet = [push(scene, r) for r in rows]
    bullet_wall = time.perf_counter() - t0
    tip_r = [r["outcome"] == "tilted" for r in rows]
    tip_b = [o == "tilted" for o, _ in bullet]
    diffs = [1000 * math.dist(r["after"][:2], b[:2]) for r, (o, b), tr, tb in zip(rows, bullet, tip_r, tip_b)
             if not tr and not tb and r["outcome"] == "ok" and o == "ok"]
    n = max(1, len(rows))
    rapier_wall = sum(r["wall_s"] for r in rows)
    return {
        "object": obj,
        "pushes": len(rows),
        "tipped_rapier": sum(tip_r) / n,
        "tipped_pybullet": sum(tip_b) / n,
        "only_rapier": sum(a and not b for a, b in zip(tip_r, tip_b)),
        "only_pybullet": sum(b and not a for a, b in zip(tip_r, tip_b)),
        "no_contact_rapier": sum(r["outcome"] == "no_contact" for r in rows) / n,
        "no_contact_pybullet": sum(o == "no_contact" for o, _ in bullet) / n,
        "squeezed_rapier": sum(r["outcome"] == "squeezed" for r in rows) / n,
        "squeezed_pybullet": sum(o == "squeezed" for o, _ in bullet) / n,
        "pose_diff_median_mm": pct(diffs, 0.5),
        "pose_diff_p90_mm": pct(diffs, 0.9),
        "rapier_wall_s_per_push": rapier_wall / n,
        "pybullet_wall_s_per_push": bullet_wall / n,
        "solver_substeps": rapier["summary"]["solver_substeps"],
        "pgs_iterations": rapier["summary"]["pgs_iterations"],
        "contact_recycling": rapier["summary"]["contact_recycling"],
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", default="cube,clamp,link6,link7")
    ap.add_argument("--limit", type=int, default=300)
    ap.add_argument("--data", type=Path, default=Path("data"))
    ap.add_argument("--bags", default="{data}/dynamics/{object}/pushes", help="each object's collection")
    ap.add_argument("--nerfpush", default="target/debug/nerfpush")
    ap.add_argument("--rapier-args", default="", help="more arguments for `nerfpush bench replay` (e.g. --substeps 4)")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    p.connect(p.DIRECT)
    out = []
    for obj in a.objects.split(","):
        bags = a.bags.format(data=a.data, object=obj)
        cmd = [a.nerfpush, "bench", "replay", "--object", obj, "--bags", bags, "--limit", str(a.limit), "--json"] + a.rapier_args.split()
        rapier = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True,
                                           env={"NERFPUSH_DATA": str(a.data), "PATH": "/usr/bin:/bin"}).stdout)
        out.append(compare(obj, rapier, a.data))
    if a.json:
        print(json.dumps({"engine": f"pybullet {p.getAPIVersion()}", "objects": out}))
        return
    print(f"{'object':8} {'pushes':>6} {'tipped rapier':>13} {'tipped bullet':>13} {'only r/b':>9} {'no contact r/b':>15} "
          f"{'pose diff med/p90 mm':>21} {'s/push r/b':>12}")
    for r in out:
        print(f"{r['object']:8} {r['pushes']:6d} {100 * r['tipped_rapier']:12.1f}% {100 * r['tipped_pybullet']:12.1f}% "
              f"{r['only_rapier']:4d}/{r['only_pybullet']:<4d} {100 * r['no_contact_rapier']:6.1f}/{100 * r['no_contact_pybullet']:<6.1f}% "
              f"{r['pose_diff_median_mm']:9.1f}/{r['pose_diff_p90_mm']:<9.1f} {r['rapier_wall_s_per_push']:5.2f}/{r['pybullet_wall_s_per_push']:<5.2f}")
    print(f"rapier: {out[0]['solver_substeps']} substep(s), {out[0]['pgs_iterations']} PGS iterations, contact recycling {out[0]['contact_recycling']}; {statistics.mean(r['pybullet_wall_s_per_push'] / max(1e-9, r['rapier_wall_s_per_push']) for r in out):.2f}x "
          "PyBullet's wall time per push over rapier's (mean over the objects)")


if __name__ == "__main__":
    main()
