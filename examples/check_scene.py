#!/usr/bin/env python3
"""Checks the /scene channel of a granrot run file against the official Foxglove schemas
(PyPI `foxglove-schemas-protobuf`): the FileDescriptorSet embedded in the file must match
theirs field by field for every message type foxglove.SceneUpdate uses, and every /scene
message must parse with their classes and hold one entity per species plus the cylinder.
When the file has /particles point clouds (granrot-sim --point-cloud-every), the same holds
for foxglove.PointCloud, and every cloud must hold one 13-byte point (f32 x, y, z, u8
species) per grain, with as many big grains as the /scene update of the same time.

usage: check_scene.py RUN.mcap
"""

import struct
import sys

from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from google.protobuf.descriptor_pb2 import FileDescriptorProto, FileDescriptorSet
from mcap.reader import make_reader


def official_files(file_descriptor, out):
    """The file of `file_descriptor` and all its dependencies, as FileDescriptorProtos."""
    if file_descriptor.name in out:
        return
    for dep in file_descriptor.dependencies:
        official_files(dep, out)
    proto = FileDescriptorProto()
    file_descriptor.CopyToProto(proto)
    out[file_descriptor.name] = proto


def messages_by_name(files):
    """Full name -> DescriptorProto for every (nested) message in `files`."""
    out = {}

    def walk(prefix, message):
        name = f"{prefix}.{message.name}"
        out[name] = message
        for nested in message.nested_type:
            walk(name, nested)

    for f in files:
        for m in f.message_type:
            walk(f.package, m)
    return out


def enums_by_name(files):
    out = {}

    def walk(prefix, message):
        for e in message.enum_type:
            out[f"{prefix}.{message.name}.{e.name}"] = e
        for nested in message.nested_type:
            walk(f"{prefix}.{message.name}", nested)

    for f in files:
        for e in f.enum_type:
            out[f"{f.package}.{e.name}"] = e
        for m in f.message_type:
            walk(f.package, m)
    return out


def field_signature(field):
    return (field.name, field.number, field.type, field.label, field.type_name,
            field.HasField("oneof_index") and field.oneof_index)


def compare(embedded_files, root, official_class=SceneUpdate):
    """Differences between the embedded and the official definitions of `root` and every type
    it references."""
    official = {}
    official_files(official_class.DESCRIPTOR.file, official)
    ours_m, theirs_m = messages_by_name(embedded_files), messages_by_name(official.values())
    ours_e, theirs_e = enums_by_name(embedded_files), enums_by_name(official.values())
    problems, seen, todo = [], set(), [root]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        if name in theirs_e:
            if name not in ours_e:
                problems.append(f"enum {name} missing from the file")
            elif [(v.name, v.number) for v in ours_e[name].value] != [
                (v.name, v.number) for v in theirs_e[name].value
            ]:
                problems.append(f"enum {name} differs")
            continue
        if name not in theirs_m:
            problems.append(f"{name} is not an official type")
            continue
        if name not in ours_m:
            problems.append(f"message {name} missing from the file")
            continue
        ours = {f.number: field_signature(f) for f in ours_m[name].field}
        theirs = {f.number: field_signature(f) for f in theirs_m[name].field}
        for number in sorted(set(ours) | set(theirs)):
            if ours.get(number) != theirs.get(number):
                problems.append(f"{name} field {number}: file {ours.get(number)} vs official {theirs.get(number)}")
        for f in theirs_m[name].field:
            if f.type_name:
                todo.append(f.type_name.lstrip("."))
    return problems, len(seen)


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        if summary is None:
            raise SystemExit(f"{path}: no summary (truncated file?)")
        channels = [c for c in summary.channels.values() if c.topic == "/scene"]
        if len(channels) != 1:
            raise SystemExit("expected exactly one /scene channel")
        channel = channels[0]
        schema = summary.schemas[channel.schema_id]
        if schema.name != "foxglove.SceneUpdate" or schema.encoding != "protobuf":
            raise SystemExit(f"/scene schema is {schema.name} ({schema.encoding})")
        if channel.message_encoding != "protobuf":
            raise SystemExit("/scene message encoding is not protobuf")
        embedded = FileDescriptorSet.FromString(schema.data).file
        problems, checked = compare(embedded, "foxglove.SceneUpdate")
        if problems:
            raise SystemExit("embedded descriptor differs from foxglove-schemas-protobuf:\n  "
                             + "\n  ".join(problems))
        print(f"descriptor: {checked} types match the official foxglove schemas field by field")

        run = next((m.metadata for m in reader.iter_metadata() if m.name == "granrot.run"), {})
        n = int(run.get("n_particles", -1))
        updates = 0
        for _, _, message in reader.iter_messages(topics=["/scene"]):
            update = SceneUpdate.FromString(message.data)
            ids = [e.id for e in update.entities]
            if sorted(ids) != ["big", "cylinder", "small"]:
                raise SystemExit(f"scene entities {ids}")
            spheres = sum(len(e.spheres) for e in update.entities)
            if n >= 0 and spheres != n:
                raise SystemExit(f"{spheres} spheres for {n} particles")
            cylinder = next(e for e in update.entities if e.id == "cylinder").cylinders
            if len(cylinder) != 1 or abs(cylinder[0].size.z - float(run["length"])) > 1e-9:
                raise SystemExit("cylinder missing or of the wrong length")
            for e in update.entities:
                colours = {(s.color.r, s.color.g, s.color.b) for s in e.spheres}
                if len(colours) > 1:
                    raise SystemExit(f"entity {e.id} mixes colours")
            updates += 1
        if updates == 0:
            raise SystemExit("no /scene messages")
        print(f"scene: {updates} SceneUpdate messages parsed with the official classes, "
              f"{spheres} spheres each")
        check_clouds(reader, summary, n)
        print("check_scene: OK")


CLOUD_FIELDS = [("x", 0, PackedElementField.FLOAT32), ("y", 4, PackedElementField.FLOAT32),
                ("z", 8, PackedElementField.FLOAT32), ("species", 12, PackedElementField.UINT8)]


def check_clouds(reader, summary, n):
    """The /particles point clouds, if the file has that channel."""
    channels = [c for c in summary.channels.values() if c.topic == "/particles"]
    if not channels:
        print("particles: no /particles channel (written only with --point-cloud-every)")
        return
    schema = summary.schemas[channels[0].schema_id]
    if schema.name != "foxglove.PointCloud":
        raise SystemExit(f"/particles schema is {schema.name}")
    problems, checked = compare(FileDescriptorSet.FromString(schema.data).file,
                                "foxglove.PointCloud", PointCloud)
    if problems:
        raise SystemExit("embedded PointCloud descriptor differs:\n  " + "\n  ".join(problems))
    big_at = {}
    for _, _, message in reader.iter_messages(topics=["/scene"]):
        update = SceneUpdate.FromString(message.data)
        big_at[message.log_time] = sum(len(e.spheres) for e in update.entities if e.id == "big")
    clouds = matched = 0
    for _, _, message in reader.iter_messages(topics=["/particles"]):
        cloud = PointCloud.FromString(message.data)
        fields = [(f.name, f.offset, f.type) for f in cloud.fields]
        if cloud.point_stride != 13 or fields != CLOUD_FIELDS:
            raise SystemExit(f"point cloud layout: stride {cloud.point_stride}, fields {fields}")
        if len(cloud.data) != 13 * n:
            raise SystemExit(f"{len(cloud.data)} bytes of points for {n} grains")
        points = list(struct.iter_unpack("<fffB", cloud.data))
        species = [p[3] for p in points]
        if set(species) - {0, 1}:
            raise SystemExit(f"species {sorted(set(species))}")
        if message.log_time in big_at:
            if species.count(1) != big_at[message.log_time]:
                raise SystemExit("the cloud and the scene of the same time differ in big grains")
            matched += 1
        clouds += 1
    if clouds == 0:
        raise SystemExit("a /particles channel without messages")
    print(f"particles: {clouds} PointCloud messages parsed with the official classes "
          f"({checked} types match), {n} points each, {matched} checked against /scene")


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit(__doc__)
    main(sys.argv[1])
