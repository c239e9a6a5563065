#!/usr/bin/env python3
"""Checks a `trunkline extract --mcap-out` file with an independent reader.

Uses the official Python `mcap` reader and `mcap-protobuf-support` (which builds the
protobuf classes from the schema stored in the file), so nothing here shares code with
trunkline. Checks, per scan: a foxglove.SceneUpdate whose entity has one cylinder per
trunk, with size (2R, 2R, length), a unit quaternion, a pose on the trunk axis midpoint;
a trunkline.TrunkArray (JSON) with the same trunks; the PointCloud2 cloud passed through
(schema sensor_msgs/msg/PointCloud2, CDR header parsed by hand).

Usage: check_mcap.py FILE.mcap [EXPECTED_SCANS]
Prints a JSON summary; exits 1 on any failure, 3 when the packages are missing.
"""

import json
import math
import struct
import sys

try:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
except ImportError as e:  # pragma: no cover
    print(f"missing python packages: {e}", file=sys.stderr)
    sys.exit(3)


def fail(msg):
    print(f"check_mcap: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def cdr_pointcloud2_header(data):
    """height, width, frame_id of a CDR PointCloud2 (plain CDR, either endianness)."""
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        fail("PointCloud2: bad CDR encapsulation")
    e = "<" if data[1] == 1 else ">"
    body = data[4:]
    pos = 8  # stamp
    (n,) = struct.unpack_from(e + "I", body, pos)
    pos += 4
    frame = body[pos : pos + n - 1].decode()
    pos += n
    pos = (pos + 3) // 4 * 4
    height, width = struct.unpack_from(e + "II", body, pos)
    return height, width, frame


def main():
    if len(sys.argv) < 2:
        fail("usage: check_mcap.py FILE.mcap [EXPECTED_SCANS]")
    path = sys.argv[1]
    expected = int(sys.argv[2]) if len(sys.argv) > 2 else None
    scenes, arrays, clouds = [], [], []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        if summary is None:
            fail("no summary section")
        scene_topics = [
            ch.topic
            for ch in summary.channels.values()
            if ch.topic.startswith("/trunkline") and ch.topic.endswith("/scene")
        ]
        for schema, channel, message, decoded in reader.iter_decoded_messages(topics=scene_topics):
            if schema.name != "foxglove.SceneUpdate" or schema.encoding != "protobuf":
                fail(f"scene schema {schema.name}/{schema.encoding}")
            scenes.append((message.log_time, decoded, channel.topic[: -len("/scene")]))
    with open(path, "rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages():
            if channel.topic.startswith("/trunkline") and channel.topic.endswith("/trunks"):
                if schema.name != "trunkline.TrunkArray" or channel.message_encoding != "json":
                    fail(f"trunk array schema {schema.name}/{channel.message_encoding}")
                json.loads(schema.data)  # the JSON schema parses
                arrays.append((message.log_time, json.loads(message.data)))
            elif schema is not None and schema.name == "sensor_msgs/msg/PointCloud2":
                if channel.message_encoding != "cdr":
                    fail(f"cloud encoding {channel.message_encoding}")
                clouds.append((message.log_time, cdr_pointcloud2_header(message.data)))
    if len(scenes) != len(arrays) or len(scenes) != len(clouds):
        fail(f"{len(scenes)} scenes, {len(arrays)} trunk arrays, {len(clouds)} clouds")
    if expected is not None and len(scenes) != expected:
        fail(f"{len(scenes)} scans, expected {expected}")
    cylinders = 0
    for (t_s, scene, prefix), (t_a, arr), (t_c, cloud) in zip(scenes, arrays, clouds):
        if not (t_s == t_a == t_c):
            fail(f"log times differ: {t_s} {t_a} {t_c}")
        if len(scene.entities) != 1:
            fail(f"{len(scene.entities)} entities")
        ent = scene.entities[0]
        # One landmark topic per input topic; the entity id names it, never a file path.
        if ent.id != f"trunks:{prefix}":
            fail(f"entity id {ent.id!r} on {prefix}/scene")
        if ent.frame_id != arr["frame_id"] or ent.frame_id != cloud[2]:
            fail(f"frames differ: {ent.frame_id} {arr['frame_id']} {cloud[2]}")
        trunks = arr["trunks"]
        if len(ent.cylinders) != len(trunks):
            fail(f"{len(ent.cylinders)} cylinders for {len(trunks)} trunks")
        stamp = arr["timestamp"]
        if ent.timestamp.seconds != stamp["sec"] or ent.timestamp.nanos != stamp["nsec"]:
            fail("entity timestamp differs from the trunk array's")
        for c, t in zip(ent.cylinders, trunks):
            b, top, r = t["bottom_m"], t["top_m"], t["radius_m"]
            length = math.dist(b, top)
            if abs(c.size.x - 2 * r) > 1e-9 or abs(c.size.y - 2 * r) > 1e-9:
                fail(f"cylinder diameter {c.size.x} for radius {r}")
            if abs(c.size.z - length) > 1e-9:
                fail(f"cylinder length {c.size.z} for axis length {length}")
            mid = [(p + q) / 2 for p, q in zip(b, top)]
            pos = c.pose.position
            if math.dist(mid, [pos.x, pos.y, pos.z]) > 1e-9:
                fail("cylinder not centred on the axis midpoint")
            q = c.pose.orientation
            n = math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2)
            if abs(n - 1) > 1e-9:
                fail(f"quaternion norm {n}")
            # Rotating +Z by q must give the axis direction.
            zx = 2 * (q.x * q.z + q.w * q.y)
            zy = 2 * (q.y * q.z - q.w * q.x)
            zz = 1 - 2 * (q.x**2 + q.y**2)
            d = [(p - s) / length for p, s in zip(top, b)] if length > 0 else t["direction"]
            if math.dist([zx, zy, zz], d) > 1e-6:
                fail(f"cylinder axis {[zx, zy, zz]} vs trunk {d}")
            if c.color.a <= 0:
                fail("transparent cylinder")
            cylinders += 1
    print(
        json.dumps(
            {
                "scans": len(scenes),
                "cylinders": cylinders,
                "clouds": [list(c[1][:2]) for c in clouds],
                "channels": sorted(ch.topic for ch in summary.channels.values()),
            }
        )
    )


if __name__ == "__main__":
    main()
