#!/usr/bin/env python3
"""A second, independent reader (Open3D, Debian's python3-open3d) reads the PLY files we write.

Usage: open3d_reads_our_ply.py SURFELWAVE_CLI SCRATCH_DIR
Writes one generated surfel set in all three encodings, reads each with Open3D, and checks that
the points, normals and colours equal those of our ASCII file parsed here by hand.
"""
import os
import subprocess
import sys

import numpy as np
import open3d as o3d


def parse_ascii_ply(path):
    with open(path, "r", encoding="ascii") as f:
        names, count = [], 0
        for line in f:
            words = line.split()
            if words[0] == "element" and words[1] == "vertex":
                count = int(words[2])
            elif words[0] == "property":
                names.append(words[-1])
            elif words[0] == "end_header":
                break
        rows = np.loadtxt(f, max_rows=count)
    return {name: rows[:, i] for i, name in enumerate(names)}, count


def main():
    cli, scratch = sys.argv[1], sys.argv[2]
    os.makedirs(scratch, exist_ok=True)
    paths = {}
    for flag in ["--ascii", "", "--big-endian"]:
        path = os.path.join(scratch, "open3d%s.ply" % flag.replace("-", "_"))
        cmd = [cli, "generate", "blob", path, "--count", "3000", "--seed", "3"] + ([flag] if flag else [])
        subprocess.run(cmd, check=True, stderr=subprocess.DEVNULL)
        paths[flag] = path

    columns, count = parse_ascii_ply(paths["--ascii"])
    assert count == 3000, count
    xyz = np.stack([columns["x"], columns["y"], columns["z"]], axis=1)
    nxyz = np.stack([columns["nx"], columns["ny"], columns["nz"]], axis=1)
    rgb = np.stack([columns["red"], columns["green"], columns["blue"]], axis=1) / 255.0

    failures = 0
    for flag, path in paths.items():
        cloud = o3d.io.read_point_cloud(path)
        points = np.asarray(cloud.points)
        checks = {
            "count": len(points) == count,
            "points": len(points) == count and np.allclose(points, xyz, rtol=0, atol=1e-6),
            "normals": cloud.has_normals() and np.allclose(np.asarray(cloud.normals), nxyz, rtol=0, atol=1e-6),
            "colors": cloud.has_colors() and np.allclose(np.asarray(cloud.colors), rgb, rtol=0, atol=1e-6),
        }
        for name, ok in checks.items():
            print("%-4s %-13s %s" % ("ok" if ok else "FAIL", os.path.basename(path), name))
            failures += 0 if ok else 1
    print("%d passed, %d failed" % (4 * len(paths) - failures, failures))
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
