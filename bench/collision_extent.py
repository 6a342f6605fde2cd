#!/usr/bin/env python3
"""How tall each object is in the simulator (its collision parts) against its object.json.

The simulator collides with the convex parts `nerfpush assets` wrote (data/objects/O/collision,
placed by the URDF's collision origin); object.json's extents come from the visual mesh, which the
renders and so the NeRF see. Prints per object the parts' height range above the table and the
visual height.  Usage: python3 bench/collision_extent.py [--data data] [objects...]
Standard library only.
"""
import argparse
import glob
import json
import math
import os
import re
import struct


def rotation(r, p, y):
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return [[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr]]


def stl_vertices(path):
    b = open(path, "rb").read()
    if b[:5] == b"solid" and b"facet" in b[:300]:
        return [tuple(map(float, l.split()[1:4])) for l in b.decode().splitlines()
                if l.strip().startswith("vertex")]
    n = struct.unpack("<I", b[80:84])[0]
    out = []
    for i in range(n):
        d = struct.unpack("<12f", b[84 + 50 * i:84 + 50 * i + 48])
        out += [d[3:6], d[6:9], d[9:12]]
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default=os.environ.get("NERFPUSH_DATA", "data"))
    ap.add_argument("objects", nargs="*", default=["cube", "clamp", "link6", "link7"])
    a = ap.parse_args()
    for o in a.objects:
        d = os.path.join(a.data, "objects", o)
        info = json.load(open(os.path.join(d, "object.json")))
        urdf = open(os.path.join(d, f"{o}.urdf")).read()
        m = re.search(r'<collision[^>]*><origin xyz="([^"]*)" rpy="([^"]*)"/>', urdf)
        xyz = [float(v) for v in m.group(1).split()] if m else [0.0] * 3
        R = rotation(*[float(v) for v in m.group(2).split()]) if m else rotation(0, 0, 0)
        parts = sorted(glob.glob(os.path.join(d, "collision", "*.stl"))) or [os.path.join(d, f"{o}.stl")]
        zs = []
        for f in parts:
            for v in stl_vertices(f):
                zs.append(sum(R[2][k] * v[k] for k in range(3)) + xyz[2] + info["com_height_m"])
        print(f"{o}: {len(parts)} collision part(s) from z = {min(zs):.4f} to {max(zs):.4f} m above "
              f"the table; object.json (the visual mesh) is {info['extents_m'][2]:.4f} m tall")


if __name__ == "__main__":
    main()
