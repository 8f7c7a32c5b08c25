#!/usr/bin/env python3
"""Checks files written by `granrot-export` with the readers their users have: OVITO
(`ovito.io.import_file`) for the XYZ and the LAMMPS dump, ASE (`ase.io.read`) for the XYZ,
MDAnalysis (`MDAnalysis.Universe`) for the LAMMPS dump and the XYZ, VTK
(`vtkXMLPolyDataReader`) for the .vtp files of a .pvd collection, and numpy for the .npz. The reference is the granrot run file itself, decoded independently of granrot's
Rust code by ../read_run.py's port of the frame codec.

For every exported frame (matched to the run's frame by step) it checks the particle count,
ids, species (type names), radii, masses, and that every coordinate equals the run's decoded coordinate within a
tenth of the run's frame precision; it also checks that the export holds exactly the
frames that --from/--until/--every select, the container (cell, periodic flags), times,
masses (m = d^3: ASE's centre of mass is the run's), that no reader takes the grains for
chemical elements, and for the npz the slice history, the checkpoints' velocities and
that every array is compressed. With --info (the output of `granrot-info --json`) the
npz counts are compared with granrot-info's.

A reader that cannot be imported or cannot run here is reported on a line starting with
"SKIP" and the reason; --require NAME (ovito, mdanalysis) turns that into a failure. Exit status 1 on any
failed check.

usage: verify.py RUN.mcap [--xyz F] [--dump F] [--pvd F] [--npz F] [--info F]
                 [--from T] [--until T] [--every N] [--species all|small|big]
"""

import argparse
import json
import os
import sys
import xml.etree.ElementTree as ET

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from read_run import LAYOUT_KEY, decode_frame  # noqa: E402

from mcap.reader import make_reader  # noqa: E402
from mcap_protobuf.decoder import DecoderFactory  # noqa: E402

XYZ_LABEL = {0: "small", 1: "big"}


class Failure(Exception):
    pass


def check(cond, what):
    if not cond:
        raise Failure(what)


class Reference:
    """What the run file holds, decoded from the file."""

    def __init__(self, path):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            run = next(m.metadata for m in reader.iter_metadata() if m.name == "granrot.run")
            self.length = float(run["length"])
            self.diameter = float(run["diameter"])
            self.periodic = run["periodic"] == "true"
            self.precision = float(run["frame_precision"])
            self.omega = float(run["omega"])
            self.dt = float(run["dt"])
            self.frames = []  # (step, time, turn, positions N x 3)
            self.slices = []  # (turn, small_fraction)
            self.checkpoints = []  # (step, turn, positions, velocities, angular velocities)
            keyframe = None
            for _, channel, message, d in reader.iter_decoded_messages(
                topics=["/granrot/particles", "/granrot/frame", "/granrot/slices",
                        "/granrot/checkpoint"]
            ):
                if channel.topic == "/granrot/checkpoint":
                    xyz = [np.array(v, dtype=np.float64).reshape(-1, 3)
                           for v in (d.positions, d.velocities, d.angular_velocities)]
                    self.checkpoints.append((d.step, d.turn, *xyz))
                elif channel.topic == "/granrot/particles":
                    self.species = np.array(d.species, dtype=np.int64)
                    self.diameters = np.array(d.diameters, dtype=np.float64)
                elif channel.topic == "/granrot/slices":
                    self.slices.append((d.turn, np.array(d.small_fraction, dtype=np.float64)))
                else:
                    flat, header = decode_frame(d.data, keyframe if d.codec == 2 else None)
                    if header["layout"] == LAYOUT_KEY:
                        keyframe = flat
                    pos = np.array(flat, dtype=np.float64).reshape(-1, 3)
                    self.frames.append((d.step, d.time, d.turn, pos))
        self.n = len(self.species)
        self.masses = self.diameters**3

    def select(self, first, last, every):
        """The frames the export should hold, as granrot-export chooses them."""
        eps = 1e-9
        chosen = [
            fr
            for fr in self.frames
            if (first is None or fr[2] >= first - eps) and (last is None or fr[2] <= last + eps)
        ]
        return chosen[::every]

    def select_slices(self, first, last):
        eps = 1e-9
        return [
            s
            for s in self.slices
            if (first is None or s[0] >= first - eps) and (last is None or s[0] <= last + eps)
        ]

    def select_checkpoints(self, first, last):
        eps = 1e-9
        return [
            c
            for c in self.checkpoints
            if (first is None or c[1] >= first - eps) and (last is None or c[1] <= last + eps)
        ]


class Checker:
    def __init__(self, ref, args):
        self.ref = ref
        self.frames = ref.select(args.from_turn, args.until_turn, args.every)
        self.slices = ref.select_slices(args.from_turn, args.until_turn)
        self.checkpoints = ref.select_checkpoints(args.from_turn, args.until_turn)
        self.required = set(args.require)
        wanted = {"all": (0, 1), "small": (0,), "big": (1,)}[args.species]
        self.ids = np.array([i for i in range(ref.n) if ref.species[i] in wanted], dtype=np.int64)
        self.by_step = {fr[0]: fr for fr in self.frames}
        self.tol = ref.precision / 10
        self.passed = 0
        self.failed = 0
        self.skipped = []
        check(len(self.frames) > 0, "the selection holds no frames")

    def coords(self, what, step, ids, pos):
        """Positions `pos` of particles `ids` in the frame of `step` match the run's."""
        check(step in self.by_step, f"{what}: step {step} is not a selected frame of the run")
        ref = self.by_step[step][3][ids]
        pos = np.asarray(pos, dtype=np.float64)
        check(pos.shape == ref.shape, f"{what}: positions of shape {pos.shape}, expected {ref.shape}")
        err = np.max(np.abs(pos - ref)) if len(ids) else 0.0
        check(err <= self.tol, f"{what}: a coordinate is off by {err:.3g} (> {self.tol:.3g})")

    def same_ids(self, what, ids):
        ids = np.asarray(ids, dtype=np.int64)
        check(np.array_equal(np.sort(ids), self.ids), f"{what}: the particle ids differ from the run's")
        return ids

    def radii(self, what, ids, radius):
        want = self.ref.diameters[ids] / 2
        err = np.max(np.abs(np.asarray(radius) - want)) if len(ids) else 0.0
        check(err <= 1e-6, f"{what}: a radius is off by {err:.3g}")

    def masses(self, what, ids, masses):
        want = self.ref.masses[ids]
        err = np.max(np.abs(np.asarray(masses) / want - 1)) if len(ids) else 0.0
        check(err <= 1e-5, f"{what}: a mass is off by {err:.3g} (relative; m = d^3)")

    def steps(self, what, steps):
        want = [fr[0] for fr in self.frames]
        check(list(steps) == want, f"{what}: frames at steps {list(steps)[:5]}..., expected {want[:5]}...")

    def run(self, name, fn, *args):
        try:
            fn(*args)
            print(f"PASS {name}")
            self.passed += 1
        except Failure as e:
            print(f"FAIL {name}: {e}")
            self.failed += 1
        except ImportError as e:
            if name.split()[0] in self.required:
                print(f"FAIL {name}: required, but cannot import: {e}")
                self.failed += 1
            else:
                self.skip(name, f"cannot import: {e}")
        except Exception as e:  # the reader refused the file, or it lacks what we look up
            msg = " ".join(str(e).split())
            print(f"FAIL {name}: {type(e).__name__}: {msg}")
            self.failed += 1

    def skip(self, name, reason):
        reason = " ".join(str(reason).split())
        print(f"SKIP {name}: {reason}")
        self.skipped.append(name)

    # --- OVITO ---------------------------------------------------------------------------

    def ovito_cell(self, what, data):
        ref = self.ref
        cell = np.array(data.cell[...])
        want = np.array(
            [
                [ref.diameter, 0, 0, -ref.diameter / 2],
                [0, ref.length, 0, -ref.length / 2],
                [0, 0, ref.diameter, -ref.diameter / 2],
            ]
        )
        check(np.allclose(cell, want), f"{what}: cell {cell.tolist()}, expected {want.tolist()}")
        pbc = tuple(bool(p) for p in data.cell.pbc)
        check(pbc == (False, ref.periodic, False), f"{what}: periodic flags {pbc}")

    def ovito_xyz(self, path):
        from ovito.io import import_file

        pipeline = import_file(path)
        n = pipeline.source.num_frames
        check(n == len(self.frames), f"OVITO finds {n} frames, expected {len(self.frames)}")
        steps = []
        for k in range(n):
            data = pipeline.compute(k)
            what = f"OVITO xyz frame {k}"
            p = data.particles
            check(p.count == len(self.ids), f"{what}: {p.count} particles, expected {len(self.ids)}")
            ids = self.same_ids(what, p["Particle Identifier"][...])
            step = int(data.attributes["Step"])
            steps.append(step)
            self.coords(what, step, ids, p.positions[...])
            self.radii(what, ids, p["Radius"][...])
            names = {t.id: t.name for t in p.particle_types.types}
            labels = [names[t] for t in p.particle_types[...]]
            want = [XYZ_LABEL[s] for s in self.ref.species[ids]]
            check(labels == want, f"{what}: particle types differ from the run's species")
            self.masses(what, ids, p["masses"][...])
            self.ovito_cell(what, data)
            t = self.by_step[step]
            check(abs(data.attributes["Time"] - t[1]) <= 1e-9 * max(1, t[1]), f"{what}: Time")
            check(abs(data.attributes["Turn"] - t[2]) <= 1e-12 * max(1, t[2]), f"{what}: Turn")
        self.steps("OVITO xyz", steps)

    def ovito_dump(self, path):
        from ovito.io import import_file

        pipeline = import_file(path)
        n = pipeline.source.num_frames
        check(n == len(self.frames), f"OVITO finds {n} frames, expected {len(self.frames)}")
        steps = []
        for k in range(n):
            data = pipeline.compute(k)
            what = f"OVITO dump frame {k}"
            p = data.particles
            check(p.count == len(self.ids), f"{what}: {p.count} particles, expected {len(self.ids)}")
            # LAMMPS ids start at 1.
            ids = self.same_ids(what, np.asarray(p["Particle Identifier"][...]) - 1)
            step = int(data.attributes["Timestep"])
            steps.append(step)
            self.coords(what, step, ids, p.positions[...])
            self.radii(what, ids, p["Radius"][...])
            names = {t.id: t.name for t in p.particle_types.types}
            labels = [names[t] for t in p.particle_types[...]]
            want = [XYZ_LABEL[s] for s in self.ref.species[ids]]
            check(labels == want, f"{what}: particle type names differ from the run's species")
            self.masses(what, ids, p["Mass"][...])
            self.ovito_cell(what, data)
            # No ITEM: TIME block (MDAnalysis cannot read one): time is Timestep x dt.
            t = self.by_step[step]
            check(abs(step * self.ref.dt - t[1]) <= 1e-9 * max(1, t[1]), f"{what}: Timestep x dt")
        self.steps("OVITO dump", steps)

    # --- ASE -----------------------------------------------------------------------------

    def ase_xyz(self, path):
        import ase.io

        frames = ase.io.read(path, index=":", format="extxyz")
        check(len(frames) == len(self.frames), f"ASE reads {len(frames)} frames, expected {len(self.frames)}")
        steps = []
        for k, atoms in enumerate(frames):
            what = f"ASE xyz frame {k}"
            check(len(atoms) == len(self.ids), f"{what}: {len(atoms)} atoms, expected {len(self.ids)}")
            ids = self.same_ids(what, atoms.arrays["id"])
            step = int(atoms.info["Step"])
            steps.append(step)
            self.coords(what, step, ids, atoms.get_positions())
            self.radii(what, ids, atoms.arrays["radius"])
            want = [XYZ_LABEL[s] for s in self.ref.species[ids]]
            check(list(atoms.arrays["type"]) == want, f"{what}: types differ from the run's species")
            # Grains are not elements: ASE's dummy atom X, with the run's masses.
            check(set(atoms.get_chemical_symbols()) <= {"X"}, f"{what}: chemical symbols "
                  f"{sorted(set(atoms.get_chemical_symbols()))}, expected only X")
            self.masses(what, ids, atoms.get_masses())
            ref_pos = self.by_step[step][3][ids]
            com = np.average(ref_pos, axis=0, weights=self.ref.masses[ids])
            err = np.max(np.abs(atoms.get_center_of_mass() - com))
            check(err <= self.tol, f"{what}: centre of mass off by {err:.3g}")
            check(list(atoms.pbc) == [False, self.ref.periodic, False], f"{what}: pbc {atoms.pbc}")
            lengths = atoms.cell.lengths()
            want_len = [self.ref.diameter, self.ref.length, self.ref.diameter]
            check(np.allclose(lengths, want_len), f"{what}: cell lengths {lengths}")
        self.steps("ASE xyz", steps)

    # --- MDAnalysis ----------------------------------------------------------------------

    def mda_dump(self, path):
        import warnings

        import MDAnalysis as mda

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            u = mda.Universe(path, format="LAMMPSDUMP", dt=self.ref.dt,
                             additional_columns=["radius"])
        # Nothing guessed: masses and types come from the file ("Guessed all Masses to 1.0"
        # when a dump has no mass column).
        said = sorted({str(w.message) for w in caught})
        check(not said, f"MDAnalysis dump: warnings {said}")
        n = u.trajectory.n_frames
        check(n == len(self.frames), f"MDAnalysis finds {n} frames, expected {len(self.frames)}")
        check(len(u.atoms) == len(self.ids), f"MDAnalysis: {len(u.atoms)} atoms, expected {len(self.ids)}")
        # MDAnalysis sorts atoms by id; LAMMPS ids start at 1.
        ids = self.same_ids("MDAnalysis dump", u.atoms.ids - 1)
        want = [XYZ_LABEL[s] for s in self.ref.species[ids]]
        check(list(u.atoms.types) == want, "MDAnalysis dump: types differ from the run's species")
        self.masses("MDAnalysis dump", ids, u.atoms.masses)
        lo = np.array([-self.ref.diameter / 2, -self.ref.length / 2, -self.ref.diameter / 2])
        want_box = [self.ref.diameter, self.ref.length, self.ref.diameter, 90, 90, 90]
        steps = []
        for k, ts in enumerate(u.trajectory):
            what = f"MDAnalysis dump frame {k}"
            step = int(ts.data["step"])
            steps.append(step)
            check(np.allclose(ts.dimensions, want_box), f"{what}: box {ts.dimensions}, expected {want_box}")
            # MDAnalysis moves the box's lower corner to the origin, and keeps float32.
            self.coords(what, step, ids, u.atoms.positions.astype(np.float64) + lo)
            self.radii(what, ids, ts.data["radius"])
            t = self.by_step[step][1]
            check(abs(ts.time - t) <= 1e-9 * max(1, t), f"{what}: time {ts.time}, expected {t}")
        self.steps("MDAnalysis dump", steps)

    def mda_xyz(self, path):
        import MDAnalysis as mda

        u = mda.Universe(path, format="XYZ")
        n = u.trajectory.n_frames
        check(n == len(self.frames), f"MDAnalysis finds {n} frames, expected {len(self.frames)}")
        want = [XYZ_LABEL[s] for s in self.ref.species[self.ids]]
        check(list(u.atoms.names) == want, "MDAnalysis xyz: atom names differ from the run's species")
        # MDAnalysis's XYZ reader takes only names and positions (no box, masses or ids: the
        # comment line is skipped), in file order = ascending run id; the LAMMPS dump gives
        # MDAnalysis the rest.
        for k, ts in enumerate(u.trajectory):
            self.coords(f"MDAnalysis xyz frame {k}", self.frames[k][0], self.ids,
                        u.atoms.positions.astype(np.float64))

    # --- VTK -----------------------------------------------------------------------------

    def vtk_pvd(self, path):
        from vtkmodules.util.numpy_support import vtk_to_numpy
        from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

        root = ET.parse(path).getroot()
        check(root.get("type") == "Collection", "the .pvd is not a VTK Collection")
        sets = root.findall("./Collection/DataSet")
        check(len(sets) == len(self.frames), f".pvd lists {len(sets)} files, expected {len(self.frames)}")
        steps = []
        for k, ds in enumerate(sets):
            file = os.path.join(os.path.dirname(path), ds.get("file"))
            what = f"VTK {os.path.basename(file)}"
            reader = vtkXMLPolyDataReader()
            reader.SetFileName(file)
            reader.Update()
            check(reader.GetErrorCode() == 0, f"{what}: reader error {reader.GetErrorCode()}")
            poly = reader.GetOutput()
            check(poly.GetNumberOfPoints() == len(self.ids), f"{what}: {poly.GetNumberOfPoints()} points")
            check(poly.GetNumberOfVerts() == len(self.ids), f"{what}: {poly.GetNumberOfVerts()} vertex cells")
            pd = poly.GetPointData()
            arrays = {pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())}
            for name in ("id", "species", "radius", "diameter", "mass"):
                check(name in arrays, f"{what}: no point array {name!r} (has {sorted(arrays)})")
            ids = self.same_ids(what, vtk_to_numpy(pd.GetArray("id")))
            step = int(vtk_to_numpy(poly.GetFieldData().GetArray("step"))[0])
            steps.append(step)
            self.coords(what, step, ids, vtk_to_numpy(poly.GetPoints().GetData()))
            self.radii(what, ids, vtk_to_numpy(pd.GetArray("radius")))
            self.radii(what + " (diameter/2)", ids, vtk_to_numpy(pd.GetArray("diameter")) / 2)
            self.masses(what, ids, vtk_to_numpy(pd.GetArray("mass")))
            species = vtk_to_numpy(pd.GetArray("species"))
            check(np.array_equal(species, self.ref.species[ids]), f"{what}: species differ")
            t = self.by_step[step]
            check(abs(float(ds.get("timestep")) - t[1]) <= 1e-9 * max(1, t[1]), f"{what}: .pvd timestep")
        self.steps("VTK", steps)

    # --- numpy ---------------------------------------------------------------------------

    def npz(self, path, info):
        import zipfile

        with zipfile.ZipFile(path) as zf:
            stored = [i.filename for i in zf.infolist() if i.compress_type != zipfile.ZIP_DEFLATED]
            check(not stored, f"npz: entries not compressed: {stored}")
            check(zf.testzip() is None, "npz: an entry fails its CRC")
        z = np.load(path)
        nf, n = len(self.frames), len(self.ids)
        shapes = {
            "positions": (nf, n, 3),
            "ids": (n,),
            "species": (n,),
            "diameters": (n,),
            "masses": (n,),
            "times": (nf,),
            "turns": (nf,),
            "steps": (nf,),
            "slice_turns": (len(self.slices),),
            "frame_precision": (),
            "container": (2,),
            "periodic": (),
        }
        for name, shape in shapes.items():
            check(name in z.files, f"npz: no array {name!r}")
            check(z[name].shape == shape, f"npz: {name} has shape {z[name].shape}, expected {shape}")
        ids = self.same_ids("npz", z["ids"])
        check(np.array_equal(ids, self.ids), "npz: ids not in ascending order")
        self.steps("npz", [int(s) for s in z["steps"]])
        pos = z["positions"]
        for k, fr in enumerate(self.frames):
            self.coords(f"npz frame {k}", fr[0], ids, pos[k])
        check(np.array_equal(z["species"], self.ref.species[ids]), "npz: species differ")
        check(np.array_equal(z["diameters"], self.ref.diameters[ids]), "npz: diameters differ")
        d = self.ref.diameters[ids]
        check(np.array_equal(z["masses"], d * d * d), "npz: masses differ from d^3")
        check(np.allclose(z["turns"], [fr[2] for fr in self.frames], rtol=1e-12, atol=0), "npz: turns")
        check(np.allclose(z["times"], [fr[1] for fr in self.frames], rtol=1e-9, atol=1e-12), "npz: times")
        check(float(z["frame_precision"]) == self.ref.precision, "npz: frame_precision")
        check(list(z["container"]) == [self.ref.length, self.ref.diameter], "npz: container")
        check(bool(z["periodic"]) == self.ref.periodic, "npz: periodic")
        nc = len(self.checkpoints)
        for name, shape in [("checkpoint_steps", (nc,)), ("checkpoint_turns", (nc,)),
                            ("checkpoint_positions", (nc, n, 3)),
                            ("checkpoint_velocities", (nc, n, 3)),
                            ("checkpoint_angular_velocities", (nc, n, 3))]:
            check(name in z.files, f"npz: no array {name!r}")
            check(z[name].shape == shape, f"npz: {name} has shape {z[name].shape}, expected {shape}")
        for k, c in enumerate(self.checkpoints):
            check(int(z["checkpoint_steps"][k]) == c[0], f"npz: checkpoint {k} step")
            for j, name in enumerate(("positions", "velocities", "angular_velocities")):
                check(np.array_equal(z[f"checkpoint_{name}"][k], c[2 + j][ids]),
                      f"npz: checkpoint {k} {name} differ from the run's")
        m = z["slice_small_fraction"]
        if self.slices:
            want = np.array([s[1] for s in self.slices])
            check(m.shape == want.shape, f"npz: slice matrix {m.shape}, expected {want.shape}")
            check(np.array_equal(m, want, equal_nan=True), "npz: slice matrix differs from the run's")
            check(np.array_equal(z["slice_turns"], [s[0] for s in self.slices]), "npz: slice_turns")
            centres = z["slice_centres"]
            check(centres.shape == (want.shape[1],), f"npz: slice_centres {centres.shape}")
            widths = np.diff(centres)
            check(np.allclose(widths, widths[0]), "npz: slice centres are not evenly spaced")
            lo, hi = centres[0] - widths[0] / 2, centres[-1] + widths[0] / 2
            check(lo >= -self.ref.length / 2 - 1e-9 and hi <= self.ref.length / 2 + 1e-9, "npz: slices outside the cylinder")
        if info is not None:
            counts = info["message_counts"]
            check(info["particle_count"] == self.ref.n, "granrot-info: particle count differs from the run's")
            if len(self.ids) == self.ref.n:
                check(n == info["particle_count"], "npz: N differs from granrot-info's particle count")
            if len(self.frames) == len(self.ref.frames):
                check(nf == counts["/granrot/frame"], f"npz: {nf} frames, granrot-info counts {counts['/granrot/frame']}")
            if len(self.slices) == len(self.ref.slices):
                ns = len(z["slice_turns"])
                check(ns == counts["/granrot/slices"], f"npz: {ns} slice snapshots, granrot-info counts {counts['/granrot/slices']}")


def ovito_usable():
    """None if OVITO imports, else why not."""
    try:
        import ovito  # noqa: F401
        from ovito.io import import_file  # noqa: F401
    except Exception as e:  # an ImportError, or a missing system library
        return f"`import ovito` fails here: {type(e).__name__}: {e}"
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run")
    ap.add_argument("--xyz")
    ap.add_argument("--dump")
    ap.add_argument("--pvd")
    ap.add_argument("--npz")
    ap.add_argument("--info", help="output of `granrot-info --json RUN`")
    ap.add_argument("--from", dest="from_turn", type=float)
    ap.add_argument("--until", dest="until_turn", type=float)
    ap.add_argument("--every", type=int, default=1)
    ap.add_argument("--species", choices=["all", "small", "big"], default="all")
    ap.add_argument("--require", action="append", default=[], choices=["ovito", "mdanalysis"],
                    help="fail instead of skipping when this reader cannot run")
    args = ap.parse_args()

    ref = Reference(args.run)
    c = Checker(ref, args)
    print(f"run: N = {ref.n}, {len(ref.frames)} frames, precision {ref.precision}; "
          f"selected {len(c.frames)} frames x {len(c.ids)} particles, tolerance {c.tol:.3g}")
    ovito_reason = ovito_usable() if (args.xyz or args.dump) else None
    if args.xyz:
        if ovito_reason:
            c.skip("ovito xyz", ovito_reason)
        else:
            c.run("ovito xyz", c.ovito_xyz, args.xyz)
        c.run("ase xyz", c.ase_xyz, args.xyz)
        c.run("mdanalysis xyz", c.mda_xyz, args.xyz)
    if args.dump:
        if ovito_reason:
            c.skip("ovito lammps-dump", ovito_reason)
        else:
            c.run("ovito lammps-dump", c.ovito_dump, args.dump)
        c.run("mdanalysis lammps-dump", c.mda_dump, args.dump)
    if args.pvd:
        c.run("vtk pvd/vtp", c.vtk_pvd, args.pvd)
    if args.npz:
        info = None
        if args.info:
            with open(args.info) as f:
                info = json.load(f)
        c.run("numpy npz", c.npz, args.npz, info)
    if "ovito" in args.require and ovito_reason:
        print(f"FAIL ovito required: {ovito_reason}")
        c.failed += 1
    print(f"verify: {c.passed} passed, {c.failed} failed, {len(c.skipped)} skipped")
    sys.exit(1 if c.failed or c.passed == 0 else 0)


if __name__ == "__main__":
    main()
