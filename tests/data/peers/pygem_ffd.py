"""Reference deformations from PyGeM's own FFD, for tests/peers.rs.

Run by hand with a PyGeM checkout (github.com/mathLab/PyGeM; numpy, scipy and matplotlib
installed; the tests do not need any of it):

    PYTHONPATH=/path/to/PyGeM python3 tests/data/peers/pygem_ffd.py /path/to/PyGeM tests/data/peers/pygem

Cases: PyGeM's own test parameters (`parameters_test_ffd_sphere.prm`, `parameters_sphere.prm`)
on every sixth point of its own sphere (`meshpoints_sphere_orig.npy`), and two parameter files
made here: a box rotated about all three axes with a negative length, and one control point
along an axis. Each case writes NAME.prm (copied or generated) and NAME.json with the points
and PyGeM's deformed points (points outside PyGeM's box stay where they are).
"""

import json
import os
import shutil
import sys

import numpy as np
from pygem import FFD


def crafted(path, dims, lengths, origin, angles, seed):
    rng = np.random.default_rng(seed)
    lines = ["[Box info]"]
    for axis, n in zip("xyz", dims):
        lines.append("n control points %s: %d" % (axis, n))
    for axis, value in zip("xyz", lengths):
        lines.append("box length %s: %r" % (axis, value))
    for axis, value in zip("xyz", origin):
        lines.append("box origin %s: %r" % (axis, value))
    for axis, value in zip("xyz", angles):
        lines.append("rotation angle %s: %r" % (axis, value))
    lines.append("")
    lines.append("[Parameters weights]")
    for axis in "xyz":
        rows = []
        for i in range(dims[0]):
            for j in range(dims[1]):
                for k in range(dims[2]):
                    rows.append("%d %d %d %r" % (i, j, k, round(float(rng.uniform(-0.3, 0.3)), 6)))
        lines.append("parameter %s: " % axis + "\n    ".join(rows))
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")


def main():
    pygem, out = sys.argv[1], sys.argv[2]
    data = os.path.join(pygem, "tests", "test_datasets")
    os.makedirs(out, exist_ok=True)
    sphere = np.load(os.path.join(data, "meshpoints_sphere_orig.npy"))[::6]
    for name in ["parameters_test_ffd_sphere", "parameters_sphere"]:
        shutil.copy(os.path.join(data, name + ".prm"), os.path.join(out, name + ".prm"))
    crafted(os.path.join(out, "rotated-negative-length.prm"), (4, 3, 5), (60.0, -80.0, 70.0),
            (-25.0, 30.0, -40.0), (12.0, -25.0, 33.0), 11)
    crafted(os.path.join(out, "one-point-along-z.prm"), (3, 4, 1), (70.0, 90.0, 60.0),
            (-35.0, -45.0, -30.0), (0.0, 0.0, 20.0), 12)
    for name in ["parameters_test_ffd_sphere", "parameters_sphere",
                 "rotated-negative-length", "one-point-along-z"]:
        ffd = FFD()
        ffd.read_parameters(os.path.join(out, name + ".prm"))
        deformed = ffd(sphere)
        moved = int(np.count_nonzero(np.any(deformed != sphere, axis=1)))
        with open(os.path.join(out, name + ".json"), "w") as f:
            json.dump({"name": name, "peer": "PyGeM FFD", "prm": name + ".prm",
                       "points": sphere.tolist(), "deformed": deformed.tolist()}, f,
                      separators=(",", ":"))
        print("wrote", name, "- points moved:", moved, "of", len(sphere))


main()
