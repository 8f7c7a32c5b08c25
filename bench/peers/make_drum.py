#!/usr/bin/env python3
"""Initial state of a granrot preset (A, J, T, ...) as LAMMPS/LIGGGHTS data files.

Sites follow granrot's FCC filling rule (model/src/init.rs): unit cell a = (4/rho)^(1/3),
n_y = largest whole number strictly below L/a, n_x = n_z = floor(D/a), the lattice
stretched to fill the D x D x L box centred on the axis, sites kept if closer than
D/2 - 1 to the axis. A capped drum (--capped, end walls at y = +-L/2) is a "closed"
region in init.rs: one cell fewer along the axis and the lattice box shortened by one
cell (L - a), so no site starts within reach of an end wall. Exactly half the sites become small particles (d uniform in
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


def sites(length, diameter, rho, capped=False):
    a = (4.0 / rho) ** (1.0 / 3.0)
    ny = max(math.ceil(length / a) - 1, 0)
    box_y = length
    if capped:
        ny -= 1
        box_y -= a
    nx = math.floor(diameter / a)
    if ny <= 0 or nx <= 0 or box_y <= 0:
        return []
    cx, cy = diameter / nx, box_y / ny
    keep2 = (0.5 * diameter - 1.0) ** 2
    out = []
    for iy in range(ny):
        for ix in range(nx):
            for iz in range(nx):
                for ox, oy, oz in FCC:
                    x = -0.5 * diameter + (ix + ox) * cx
                    z = -0.5 * diameter + (iz + oz) * cx
                    y = -0.5 * box_y + (iy + oy) * cy
                    if x * x + z * z < keep2:
                        out.append((x, y, z))
    return out


def write(path, atoms, ntypes, box, frame, name):
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = box
    with open(path, "w") as f:
        f.write(f"granrot preset {name} initial state ({frame} frame)\n\n")
        f.write(f"{len(atoms)} atoms\n{ntypes} atom types\n\n")
        f.write(f"{xlo} {xhi} xlo xhi\n{ylo} {yhi} ylo yhi\n{zlo} {zhi} zlo zhi\n\n")
        f.write("Atoms\n\n")
        for i, (t, d, (x, y, z)) in enumerate(atoms, start=1):
            f.write(f"{i} {t} {d:.6f} {DENSITY:.9f} {x:.6f} {y:.6f} {z:.6f}\n")


def annulus(x, r_in, r_out, segments, ratio):
    """Triangles of a flat annulus at LIGGGHTS x = `x`, centred on the axis (y = z = 0).

    Rings at radii growing by `ratio` from r_in keep the triangles near equilateral (LIGGGHTS
    rejects slivers). The hole of radius r_in is there because LIGGGHTS's surface_ang_vel
    refuses a mesh node on the rotation axis ("Rotation velocity too low"); a particle
    (radius >= 0.4) cannot pass a hole of radius 0.1.
    """
    rings = max(1, math.ceil(math.log(r_out / r_in) / math.log(ratio)))
    radii = [r_in * (r_out / r_in) ** (j / rings) for j in range(rings + 1)]

    def ring(r, k, shift):
        phi = 2 * math.pi * (k + shift) / segments
        return (x, r * math.cos(phi), r * math.sin(phi))

    tris = []
    for j in range(rings):
        # Alternate rings are turned by half a segment, which makes the triangles fatter.
        s0, s1 = 0.5 * (j % 2), 0.5 * ((j + 1) % 2)
        for k in range(segments):
            a, b = ring(radii[j], k, s0), ring(radii[j], k + 1, s0)
            c, d = ring(radii[j + 1], k, s1), ring(radii[j + 1], k + 1, s1)
            if s1 > s0:   # outer ring shifted forward: a-b-c, c-b-d
                tris += [(a, b, c), (c, b, d)]
            else:         # outer ring shifted back: a-d-c, a-b-d
                tris += [(a, d, c), (a, b, d)]
    return tris


def write_stl(path, triangles, name):
    with open(path, "w") as f:
        f.write(f"solid {name}\n")
        for t in triangles:
            (ax, ay, az), (bx, by, bz), (cx, cy, cz) = t
            u, v = (bx - ax, by - ay, bz - az), (cx - ax, cy - ay, cz - az)
            n = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
            m = math.sqrt(sum(c * c for c in n)) or 1.0
            f.write(f"facet normal {n[0] / m:.6e} {n[1] / m:.6e} {n[2] / m:.6e}\n outer loop\n")
            for p in t:
                f.write(f"  vertex {p[0]:.6f} {p[1]:.6f} {p[2]:.6f}\n")
            f.write(" endloop\nendfacet\n")
        f.write(f"endsolid {name}\n")


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--name", default="A", help="preset id, for the data files' title line")
    p.add_argument("--length", type=float, default=128.0)
    p.add_argument("--diameter", type=float, default=16.0)
    p.add_argument("--capped", action="store_true", help="flat end walls at y = +-L/2")
    p.add_argument("--rho", type=float, default=0.3)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--lammps", required=True, help="output, cylinder axis along y")
    p.add_argument("--liggghts", required=True, help="output, cylinder axis along x")
    p.add_argument("--liggghts-caps", help="output (with --capped): ASCII STL of both end walls, "
                   "LIGGGHTS frame")
    args = p.parse_args()

    pos = sites(args.length, args.diameter, args.rho, args.capped)
    if len(pos) % 2:
        pos.pop()
    rng = random.Random(args.seed)
    species = [i % 2 for i in range(len(pos))]
    rng.shuffle(species)
    atoms = []
    for s, r in zip(species, pos):
        d = rng.uniform(0.8, 1.0) if s == 0 else rng.uniform(1.1, 1.3)
        atoms.append((s + 1, d, r))

    # A margin beyond the wall keeps the non-periodic box edges out of play; with end walls
    # the axis is non-periodic too and gets the same margin.
    h, half_l = 0.5 * args.diameter + 1.0, 0.5 * args.length
    ax = half_l + 1.0 if args.capped else half_l
    write(args.lammps, atoms, 2, ((-h, h), (-ax, ax), (-h, h)), "cylinder axis y", args.name)
    # LIGGGHTS needs a third atom type for the wall's material.
    rotated = [(t, d, (y, -x, z)) for t, d, (x, y, z) in atoms]
    write(args.liggghts, rotated, 3, ((-ax, ax), (-h, h), (-h, h)), "cylinder axis x", args.name)
    if args.capped and args.liggghts_caps:
        # Out to D/2 + 0.5 so that the 48-gon's edges (at cos(pi/48) of that) clear the wall.
        r_out = 0.5 * args.diameter + 0.5
        tris = annulus(-half_l, 0.1, r_out, 48, 1.0 + 2.0 * math.pi / 48)
        tris += annulus(half_l, 0.1, r_out, 48, 1.0 + 2.0 * math.pi / 48)
        write_stl(args.liggghts_caps, tris, f"granrot_{args.name}_caps")
    print(len(atoms))


if __name__ == "__main__":
    main()
