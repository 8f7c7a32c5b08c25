#!/usr/bin/env python3
"""Initial state of granrot's preset A as LAMMPS/LIGGGHTS data files.

Sites follow granrot's FCC filling rule (sim/src/init.rs): unit cell a = (4/rho)^(1/3),
n_y = largest whole number strictly below L/a, n_x = n_z = floor(D/a), the lattice
stretched to fill the D x D x L box centred on the axis, sites kept if closer than
D/2 - 1 to the axis. Exactly half the sites become small particles (d uniform in
[0.8, 1.0]), the other half big (d uniform in [1.1, 1.3]), assigned at random; mass
d^3 means density 6/pi for both.

Two frames are written because LIGGGHTS 3.8's spinning primitive cylinder is only
usable with its axis along x (see README.md): granrot's (x, y, z) becomes LIGGGHTS's
(y, -x, z), a proper rotation, so gravity stays along -z.
"""

import argparse
import math
import random

FCC = [(0.25, 0.25, 0.25), (0.75, 0.75, 0.25), (0.75, 0.25, 0.75), (0.25, 0.75, 0.75)]
DENSITY = 6.0 / math.pi


def sites(length, diameter, rho):
    a = (4.0 / rho) ** (1.0 / 3.0)
    ny = max(math.ceil(length / a) - 1, 0)
    nx = math.floor(diameter / a)
    cx, cy = diameter / nx, length / ny
    keep2 = (0.5 * diameter - 1.0) ** 2
    out = []
    for iy in range(ny):
        for ix in range(nx):
            for iz in range(nx):
                for ox, oy, oz in FCC:
                    x = -0.5 * diameter + (ix + ox) * cx
                    z = -0.5 * diameter + (iz + oz) * cx
                    y = -0.5 * length + (iy + oy) * cy
                    if x * x + z * z < keep2:
                        out.append((x, y, z))
    return out


def write(path, atoms, ntypes, box, frame):
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = box
    with open(path, "w") as f:
        f.write(f"granrot preset A initial state ({frame} frame)\n\n")
        f.write(f"{len(atoms)} atoms\n{ntypes} atom types\n\n")
        f.write(f"{xlo} {xhi} xlo xhi\n{ylo} {yhi} ylo yhi\n{zlo} {zhi} zlo zhi\n\n")
        f.write("Atoms\n\n")
        for i, (t, d, (x, y, z)) in enumerate(atoms, start=1):
            f.write(f"{i} {t} {d:.6f} {DENSITY:.9f} {x:.6f} {y:.6f} {z:.6f}\n")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--length", type=float, default=128.0)
    p.add_argument("--diameter", type=float, default=16.0)
    p.add_argument("--rho", type=float, default=0.3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--lammps", required=True, help="output, cylinder axis along y")
    p.add_argument("--liggghts", required=True, help="output, cylinder axis along x")
    args = p.parse_args()

    pos = sites(args.length, args.diameter, args.rho)
    if len(pos) % 2:
        pos.pop()
    rng = random.Random(args.seed)
    species = [i % 2 for i in range(len(pos))]
    rng.shuffle(species)
    atoms = []
    for s, r in zip(species, pos):
        d = rng.uniform(0.8, 1.0) if s == 0 else rng.uniform(1.1, 1.3)
        atoms.append((s + 1, d, r))

    # A margin beyond the wall keeps the non-periodic box edges out of play.
    h, half_l = 0.5 * args.diameter + 1.0, 0.5 * args.length
    write(args.lammps, atoms, 2, ((-h, h), (-half_l, half_l), (-h, h)), "cylinder axis y")
    # LIGGGHTS needs a third atom type for the wall's material.
    rotated = [(t, d, (y, -x, z)) for t, d, (x, y, z) in atoms]
    write(args.liggghts, rotated, 3, ((-half_l, half_l), (-h, h), (-h, h)), "cylinder axis x")
    print(len(atoms))


if __name__ == "__main__":
    main()
