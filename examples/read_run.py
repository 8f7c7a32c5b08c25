#!/usr/bin/env python3
"""Reads a granrot run file with only the PyPI packages `mcap`, `mcap-protobuf-support` and
`zstandard`: decodes slices and diagnostics from the descriptors embedded in the file, and
frames with a port of the granrot frame codec (layout in schemas/FORMAT.md).

usage: read_run.py RUN.mcap
"""

import math
import struct
import sys

import zstandard
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

FRAME_MAGIC = b"GRF1"
HEADER = struct.Struct("<4sBBHIdqqqBBBB")  # 48 bytes, see FORMAT.md
LAYOUT_KEY, LAYOUT_DELTA = 1, 2


class FrameError(ValueError):
    pass


def unzigzag(v):
    return (v >> 1) ^ -(v & 1)


def decode_frame(data, keyframe=None):
    """Returns (flat xyz list, header dict); `keyframe` is the flat list of the referenced
    keyframe, needed for delta frames."""
    if len(data) < HEADER.size:
        raise FrameError("shorter than the header")
    magic, layout, flags, _, count, precision, ox, oy, oz, px, py, pz, _ = HEADER.unpack_from(data)
    if magic != FRAME_MAGIC or layout not in (LAYOUT_KEY, LAYOUT_DELTA):
        raise FrameError("not a granrot frame")
    if not (precision > 0 and math.isfinite(precision)) or max(px, py, pz) > 8:
        raise FrameError("bad header")
    dctx = zstandard.ZstdDecompressor()
    pos = HEADER.size
    axes = []
    for n_planes in (px, py, pz):
        values = [0] * count
        for byte in reversed(range(n_planes)):
            (length,) = struct.unpack_from("<I", data, pos)
            plane = dctx.decompress(data[pos + 4 : pos + 4 + length], max_output_size=count)
            pos += 4 + length
            if len(plane) != count:
                raise FrameError("plane has the wrong length")
            shift = 8 * byte
            values = [v | (b << shift) for v, b in zip(values, plane)]
        axes.append(values)
    if pos != len(data):
        raise FrameError("trailing bytes")
    if layout == LAYOUT_KEY:
        q = [[v + o for v in axis] for axis, o in zip(axes, (ox, oy, oz))]
    else:
        if keyframe is None or len(keyframe) != 3 * count:
            raise FrameError("delta frame without its keyframe")
        q = [
            [round(keyframe[3 * i + a] / precision) + unzigzag(v) for i, v in enumerate(axes[a])]
            for a in range(3)
        ]
    flat = []
    for i in range(count):
        flat.extend((q[0][i] * precision, q[1][i] * precision, q[2][i] * precision))
    return flat, {"layout": layout, "count": count, "precision": precision, "periodic": bool(flags & 1)}


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is None:
            raise SystemExit(f"{path}: no summary (truncated file?)")

        run = next((m.metadata for m in reader.iter_metadata() if m.name == "granrot.run"), None)
        if run is None:
            raise SystemExit("no granrot.run metadata record")
        toml = next((a for a in reader.iter_attachments() if a.name == "run.toml"), None)
        if toml is None or toml.media_type != "application/toml":
            raise SystemExit("no run.toml attachment")
        n = int(run["n_particles"])
        length = float(run["length"])
        print(f"run {run['name']}: N = {n}, L = {length}, D = {float(run['diameter'])}, "
              f"periodic = {run['periodic']}, run.toml {len(toml.data)} bytes")

        counts = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=["/granrot/particles", "/granrot/slices", "/granrot/diagnostics"]
        ):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic != "/granrot/particles" and message.log_time != round(decoded.time * 1e9):
                raise SystemExit(f"{channel.topic}: log time is not simulated time in ns")
            if channel.topic == "/granrot/particles":
                if len(decoded.species) != n or len(decoded.diameters) != n:
                    raise SystemExit("particles message does not match n_particles")
            elif channel.topic == "/granrot/slices":
                fractions = [x for x in decoded.small_fraction if not math.isnan(x)]
                if any(x < 0 or x > 1 for x in fractions):
                    raise SystemExit("small_fraction outside [0, 1]")
                last_slices = decoded
            else:
                last_diag = decoded
        for topic in ("/granrot/particles", "/granrot/slices", "/granrot/diagnostics"):
            if counts.get(topic, 0) == 0:
                raise SystemExit(f"no {topic} messages")
        print(f"particles: {counts['/granrot/particles']} message(s)")
        print(f"slices: {counts['/granrot/slices']} messages, last at turn {last_slices.turn:.3f} "
              f"with {len(last_slices.small_fraction)} slices")
        print(f"diagnostics: {counts['/granrot/diagnostics']} messages, last: "
              f"kinetic {last_diag.kinetic_translational:.4g}, contacts {last_diag.contacts}, "
              f"rebuilds {last_diag.rebuilds}")

        checkpoints = {}
        for _, _, _, cp in reader.iter_decoded_messages(topics=["/granrot/checkpoint"]):
            checkpoints[cp.step] = list(cp.positions)

        frames = 0
        checked = 0
        keyframes = {}
        frame_bytes = 0
        for schema, channel, message, frame in reader.iter_decoded_messages(topics=["/granrot/frame"]):
            # FrameCodec enum: 1 key, 2 delta.
            key = keyframes.get(frame.reference_step) if frame.codec == 2 else None
            flat, header = decode_frame(frame.data, key)
            if header["count"] != frame.count or frame.count != n:
                raise SystemExit(f"frame at step {frame.step}: count mismatch")
            if header["precision"] != frame.precision:
                raise SystemExit(f"frame at step {frame.step}: precision mismatch")
            if not all(math.isfinite(c) for c in flat):
                raise SystemExit(f"frame at step {frame.step}: non-finite coordinate")
            if header["periodic"]:
                ys = flat[1::3]
                lo, hi = -length / 2, length / 2 + frame.precision / 2
                if min(ys) < lo or max(ys) > hi:
                    raise SystemExit(f"frame at step {frame.step}: y outside the periodic box")
            if frame.step in checkpoints:
                # The checkpoint holds the exact f64 state of the same step.
                exact = checkpoints[frame.step]
                for k, (a, b) in enumerate(zip(flat, exact)):
                    d = abs(a - b)
                    if header["periodic"] and k % 3 == 1:
                        d = d % length
                        d = min(d, length - d)
                    if d > frame.precision / 2 * (1 + 1e-9) + 1e-12:
                        raise SystemExit(f"frame at step {frame.step}: coordinate {k} off by {d}")
                checked += 1
            if header["layout"] == LAYOUT_KEY:
                keyframes = {frame.step: flat}
            frames += 1
            frame_bytes += len(message.data)
            last = flat
        if frames == 0:
            raise SystemExit("no /granrot/frame messages")
        centre = [sum(last[a::3]) / n for a in range(3)]
        print(f"frames: {frames}, {frame_bytes / frames / n:.3f} bytes/particle, last centre of mass "
              f"({centre[0]:.3f}, {centre[1]:.3f}, {centre[2]:.3f})")
        print(f"frames checked against a checkpoint of the same step: {checked}")
        print("read_run: OK")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    main(sys.argv[1])
