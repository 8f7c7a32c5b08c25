#!/usr/bin/env python3
"""Renders one frame of a `granrot-export` XYZ file (or LAMMPS dump) to PNG with OVITO, as a
second option to `granrot-render`: small particles blue, big ones sand-coloured (the
colours of granrot-render), at their true radii, seen in perspective from above the
sloping free surface on the low side. Works headless: the default Tachyon renderer is a
CPU ray tracer; --renderer opengl uses OVITO's OpenGL renderer. Both need OVITO's Vulkan
loader (Debian packages libvulkan1 and mesa-vulkan-drivers: a software driver, no GPU).

usage: ovito_render.py FILE.xyz OUT.png [--frame K] [--size W H] [--renderer tachyon|opengl]
       (frame K counts from 0; default: the last frame)
"""

import argparse

from ovito.io import import_file
from ovito.vis import OpenGLRenderer, TachyonRenderer, Viewport

# The species colours of granrot-render, as RGB fractions.
COLOURS = {"small": (44 / 255, 78 / 255, 168 / 255), "big": (236 / 255, 196 / 255, 112 / 255)}
# LAMMPS dumps number the species: type 1 small, 2 big.
DUMP_TYPES = {1: "small", 2: "big"}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("input")
    ap.add_argument("output")
    ap.add_argument("--frame", type=int)
    ap.add_argument("--size", type=int, nargs=2, default=(1200, 600), metavar=("W", "H"))
    ap.add_argument("--renderer", choices=["tachyon", "opengl"], default="tachyon")
    args = ap.parse_args()

    pipeline = import_file(args.input)
    frame = pipeline.source.num_frames - 1 if args.frame is None else args.frame
    if not 0 <= frame < pipeline.source.num_frames:
        raise SystemExit(f"frame {frame} is not in 0..{pipeline.source.num_frames - 1}")

    def colour(frame, data):
        types = data.particles_.particle_types_
        for t in types.types:
            name = t.name or DUMP_TYPES.get(t.id, "")
            if name in COLOURS:
                types.make_mutable(t).color = COLOURS[name]
        # The box is the container's bounding box, not the cylinder: leave it out.
        data.cell_.vis.enabled = False

    pipeline.modifiers.append(colour)
    pipeline.add_to_scene()

    # Axis (y) left to right; the camera on the low (-x) side, above, looking down and across.
    vp = Viewport(type=Viewport.Type.Perspective, camera_dir=(0.6, 0.1, -0.8), camera_up=(0, 0, 1), fov=0.35)
    vp.zoom_all(size=tuple(args.size))
    renderer = TachyonRenderer(ambient_occlusion=False) if args.renderer == "tachyon" else OpenGLRenderer()
    vp.render_image(size=tuple(args.size), frame=frame, filename=args.output, background=(1, 1, 1),
                    renderer=renderer)
    data = pipeline.compute(frame)
    print(f"ovito_render: frame {frame} ({data.particles.count} particles) -> {args.output} "
          f"({args.size[0]} x {args.size[1]}, {args.renderer})")


if __name__ == "__main__":
    main()
