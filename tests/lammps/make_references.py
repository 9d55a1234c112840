#!/usr/bin/python3
"""Writes the reference scenes of lammps_reference_test: data/<scene>.data (the initial state, a
LAMMPS data file) and data/<scene>.ref (the LAMMPS trajectory of in.scene), from scenes.txt.

  tests/lammps/make_references.py [--data-only] [--lmp lmp]

Scenes are drawn from a fixed seed, so the data files are the same on every run; a scene of
kind "file" is a committed data file instead (a packing written by `grainsweep export-packing`).
The references are what `lmp` makes of them, each stamped on its first line with the LAMMPS
version that made it. lammps_reference_test runs in.scene again when lmp is installed and
checks that its output still equals the committed .ref files.
"""
import math
import os
import random
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DIAMETERS = (1.0, 0.9, 0.8, 0.7)
VARIABLES = ("bx", "by", "dt", "mu", "steps", "every", "amp", "omega", "vwall")


def read_scenes():
    scenes = []
    with open(os.path.join(HERE, "scenes.txt")) as f:
        for line in f:
            line = line.split("#")[0].split()
            if not line:
                continue
            keys = ("name", "kind") + VARIABLES
            scene = dict(zip(keys, line))
            scene.setdefault("vwall", "0")
            scenes.append(scene)
    return scenes


def pairs_scene(kind):
    """Pairs far apart from each other: (d_a, d_b, gap or -overlap, speed, impact parameter,
    spin of a, spin of b)."""
    if kind == "headon":
        pairs = [(1.0, 1.0, -0.001, 0.05, 0, 0, 0), (1.0, 0.7, -0.01, 0.02, 0, 0, 0),
                 (0.9, 0.8, -0.05, 0.0, 0, 0, 0), (0.8, 0.8, 0.02, 0.1, 0, 0, 0)]
    else:
        pairs = [(1.0, 0.8, 0.05, 0.1, 0.3, 0, 0), (0.9, 0.7, 0.05, 0.05, 0.6, 0.2, 0),
                 (1.0, 1.0, 0.05, 0.2, 0.1, -0.3, 0.1), (0.7, 0.8, 0.05, 0.1, 0.72, 0, 0)]
    atoms = []
    for k, (da, db, gap, speed, b, wa, wb) in enumerate(pairs):
        y = 3.0 * k
        sep = 0.5 * (da + db) + gap
        # centres a distance sep apart, the line between them at impact parameter b
        dx = math.sqrt(max(sep * sep - b * b, 0.0))
        atoms.append((1, da, -0.5 * dx, y - 0.5 * b, 0.5 * speed, 0.0, wa))
        atoms.append((1, db, 0.5 * dx, y + 0.5 * b, -0.5 * speed, 0.0, wb))
    box = (-12.0, 12.0, -3.0, 3.0 * len(pairs))
    return atoms, box


def random_grains(rng, n, x0, x1, y0, y1, periodic_y, vmax, wmax, margin=0.02):
    atoms = []
    lx, ly = x1 - x0, y1 - y0
    for k in range(n):
        d = DIAMETERS[k % 4]
        for _ in range(100000):
            x = rng.uniform(x0, x1)
            if periodic_y:
                y = rng.uniform(y0, y1)
            else:
                y = rng.uniform(y0 + 0.5 * d + margin, y1 - 0.5 * d - margin)
            ok = True
            for (_, e, xa, ya, *_rest) in atoms:
                ddx = x - xa
                ddx -= lx * round(ddx / lx)
                ddy = y - ya
                if periodic_y:
                    ddy -= ly * round(ddy / ly)
                if ddx * ddx + ddy * ddy < (0.5 * (d + e) + margin) ** 2:
                    ok = False
                    break
            if ok:
                break
        else:
            raise RuntimeError("no room for grain %d" % k)
        atoms.append((1, d, x, y, rng.uniform(-vmax, vmax), rng.uniform(-vmax, vmax),
                      rng.uniform(-wmax, wmax)))
    return atoms


def packed_cluster(rng):
    """32 grains on a jittered triangular lattice (6 x 6 sites, 4 left empty) of spacing 0.82
    in a periodic box: about half the neighbours overlap by up to ~0.2 at t = 0, and with these
    speeds and spins many contacts' tangential dashpot exceeds mu |F_n| there."""
    a = 0.82
    sites = [(a * (i + 0.5 * (j % 2)), a * math.sqrt(3) / 2 * j) for j in range(6) for i in range(6)]
    empty = set(rng.sample(range(len(sites)), 4))
    atoms = []
    for s, (x, y) in enumerate(sites):
        if s in empty:
            continue
        d = DIAMETERS[len(atoms) % 4]
        atoms.append((1, d, x + rng.uniform(-0.05, 0.05), y + rng.uniform(-0.05, 0.05),
                      rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(-0.2, 0.2)))
    return atoms, (0.0, 6 * a, 0.0, 6 * a * math.sqrt(3) / 2)


def packed_between_walls(rng):
    """The wall rows of "walls" with grains pressed into them at t = 0: three on each row, over
    a disk (overlap 0.04) or between two, and six more between (free to overlap those), moving and spinning."""
    atoms = []
    for k, (x, side) in enumerate(((0.5, -1), (2.0, -1), (4.5, -1), (1.5, 1), (3.0, 1), (5.5, 1))):
        d = DIAMETERS[k % 4]
        over_disk = abs(x - math.floor(x) - 0.5) < 1e-12
        reach = 0.5 * (d + 1.0) - 0.04
        # between two disks a grain touches both: centre height for a 0.04 overlap with each
        h = reach if over_disk else math.sqrt(reach * reach - 0.25)
        atoms.append((1, d, x, side * (2.0 - h), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1),
                      rng.uniform(-0.2, 0.2)))
    atoms += random_grains(rng, 6, 0.0, 6.0, -1.0, 1.0, False, 0.1, 0.2)
    for t, y in ((2, -2.0), (3, 2.0)):
        atoms += [(t, 1.0, k + 0.5, y, 0.0, 0.0, 0.0) for k in range(6)]
    return atoms, (0.0, 6.0, -3.0, 3.0)


def make_scene(scene):
    rng = random.Random(20261216)
    kind = scene["kind"]
    if kind in ("headon", "oblique"):
        atoms, box = pairs_scene(kind)
    elif kind == "cluster":
        atoms = random_grains(rng, 32, 0.0, 6.0, 0.0, 6.0, True, 0.1, 0.2)
        box = (0.0, 6.0, 0.0, 6.0)
    elif kind == "packed":
        atoms, box = packed_cluster(rng)
    elif kind == "wallpacked":
        atoms, box = packed_between_walls(rng)
    elif kind == "walls":
        # 6 unit wall disks per row at y = -2 (type 2) and +2 (type 3), x = k + 1/2; grains
        # start clear of the walls and of each other.
        atoms = random_grains(rng, 12, 0.0, 6.0, -1.5, 1.5, False, 0.1, 0.2)
        for t, y in ((2, -2.0), (3, 2.0)):
            atoms += [(t, 1.0, k + 0.5, y, 0.0, 0.0, 0.0) for k in range(6)]
        box = (0.0, 6.0, -3.0, 3.0)
    else:
        raise ValueError(kind)
    return atoms, box


def write_data(path, title, atoms, box):
    with open(path, "w") as f:
        f.write("%s\n\n%d atoms\n3 atom types\n\n" % (title, len(atoms)))
        f.write("%.17g %.17g xlo xhi\n%.17g %.17g ylo yhi\n-0.5 0.5 zlo zhi\n\n" % box)
        # density is irrelevant here: in.scene sets every grain's mass to d^2
        f.write("Atoms # sphere\n\n")
        for k, (t, d, x, y, *_rest) in enumerate(atoms):
            f.write("%d %d %.17g 1 %.17g %.17g 0\n" % (k + 1, t, d, x, y))
        f.write("\nVelocities\n\n")
        for k, (_t, _d, _x, _y, vx, vy, w) in enumerate(atoms):
            f.write("%d %.17g %.17g 0 0 0 %.17g\n" % (k + 1, vx, vy, w))


def write_masses(path, atoms):
    with open(path, "w") as f:
        for k, (t, d, *_rest) in enumerate(atoms):
            if t == 1:
                f.write("set atom %d mass %.17g\n" % (k + 1, d * d))


def read_data_atoms(path):
    """(type, diameter, density) of each atom of a data file, in id order."""
    with open(path) as f:
        text = f.read()
    rows = text.split("Atoms # sphere")[1].split("Velocities")[0].strip().splitlines()
    atoms = sorted((int(w[0]), int(w[1]), float(w[2]), float(w[3])) for w in map(str.split, rows))
    return [(t, d, rho) for (_id, t, d, rho) in atoms]


def masses_of_file(path):
    """A committed data file (kind "file", written by export-packing) as write_masses wants
    it: its grains' masses are d^2, written there as a read_data density."""
    atoms = []
    for t, d, rho in read_data_atoms(path):
        m = 4.0 * math.pi / 3.0 * (0.5 * d) ** 3 * rho
        if t == 1 and abs(m - d * d) > 1e-12 * d * d:
            raise ValueError("%s: a grain of mass %r, not d^2" % (path, m))
        atoms.append((t, d))
    return atoms


def lmp_version(lmp):
    """The banner line of `lmp -h`, e.g. "29 Sep 2021 - Update 2"."""
    out = subprocess.run([lmp, "-h"], check=True, capture_output=True, text=True).stdout
    for line in out.splitlines():
        if line.startswith("Large-scale Atomic/Molecular"):
            return line.split(" - ", 1)[1].strip()
    raise RuntimeError("no version in `%s -h`" % lmp)


def run_lmp(lmp, scene, workdir, out):
    args = [lmp, "-nocite", "-log", "none", "-screen", "none", "-in", os.path.join(HERE, "in.scene")]
    for key in VARIABLES:
        args += ["-var", key, scene[key]]
    args += ["-var", "scene", scene["name"], "-var", "out", out]
    subprocess.run(args, cwd=workdir, check=True)
    with open(out) as f:
        dump = f.read()
    with open(out, "w") as f:
        f.write("# LAMMPS (%s) in.scene %s\n" % (lmp_version(lmp), " ".join(
            "%s=%s" % (key, scene[key]) for key in ("name",) + VARIABLES)))
        f.write(dump)


def main():
    lmp = "lmp"
    if "--lmp" in sys.argv:
        lmp = sys.argv[sys.argv.index("--lmp") + 1]
    for scene in read_scenes():
        data = os.path.join(HERE, "data", scene["name"] + ".data")
        if scene["kind"] == "file":
            write_masses(data[:-len(".data")] + ".mass", masses_of_file(data))
        else:
            atoms, box = make_scene(scene)
            write_data(data, "grainsweep reference scene " + scene["name"], atoms, box)
            write_masses(data[:-len(".data")] + ".mass", atoms)
        if "--data-only" not in sys.argv:
            run_lmp(lmp, scene, HERE, os.path.join(HERE, "data", scene["name"] + ".ref"))
            print("wrote data/%s.ref" % scene["name"])


if __name__ == "__main__":
    main()
