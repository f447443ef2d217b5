"""A ROS 2 system on zenoh, as rmw_zenoh lays it out, for forkflow's ROS 2 bridge tests.

It is a zenoh router on loopback (standing in for rmw_zenohd; multicast scouting off) that
records every data sample of a ROS domain and every `@ros2_lv` liveliness token, and can act as a
ROS 2 lidar driver: `--relay FROM TO` takes each LaserScan published on topic FROM, decodes it
and encodes it again with rosbags, and publishes it on topic TO with its own token and
attachment; before the first one it sends a truncated LaserScan and a String on TO (both must be
dropped and counted by the bridge). It prints `ready <port>` once listening; when stdin closes it
decodes what it recorded and prints one JSON summary line.
"""

import argparse
import json
import struct
import sys
import threading
import time

import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

TS = get_typestore(Stores.ROS2_JAZZY)

TYPES = {
    "sensor_msgs::msg::dds_::LaserScan_": "sensor_msgs/msg/LaserScan",
    "nav_msgs::msg::dds_::Odometry_": "nav_msgs/msg/Odometry",
    "nav_msgs::msg::dds_::Path_": "nav_msgs/msg/Path",
    "geometry_msgs::msg::dds_::Twist_": "geometry_msgs/msg/Twist",
    "nav_msgs::msg::dds_::OccupancyGrid_": "nav_msgs/msg/OccupancyGrid",
    "tf2_msgs::msg::dds_::TFMessage_": "tf2_msgs/msg/TFMessage",
    "std_msgs::msg::dds_::String_": "std_msgs/msg/String",
}
SCAN_DDS = "sensor_msgs::msg::dds_::LaserScan_"
STRING_DDS = "std_msgs::msg::dds_::String_"
STRING_HASH = TS.hash_rihs01("std_msgs/msg/String")


def attachment(seq, gid):
    return struct.pack("<qqB", seq, time.time_ns(), 16) + gid


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--relay", nargs=2, metavar=("FROM", "TO"))
    ap.add_argument("--tls", nargs=3, metavar=("CA", "CERT", "KEY"),
                    help="listen on tls/ with mutual TLS: the CA clients' certificates must be of, and the router's own")
    args = ap.parse_args()

    conf = zenoh.Config()
    proto = "tls" if args.tls else "tcp"
    tls = []
    if args.tls:
        ca, cert, key = args.tls
        tls = [
            ("transport/link/tls/root_ca_certificate", json.dumps(ca)),
            ("transport/link/tls/listen_certificate", json.dumps(cert)),
            ("transport/link/tls/listen_private_key", json.dumps(key)),
            ("transport/link/tls/enable_mtls", "true"),
        ]
    for key, value in tls + [
        ("mode", '"router"'),
        ("listen/endpoints", json.dumps([f"{proto}/127.0.0.1:{args.port}"])),
        ("connect/endpoints", "[]"),
        ("scouting/multicast/enabled", "false"),
        ("scouting/gossip/enabled", "false"),
        ("adminspace/enabled", "false"),
    ]:
        conf.insert_json5(key, value)
    session = zenoh.open(conf)
    lock = threading.Lock()
    samples = []  # (key, payload, attachment or None)
    tokens = {}  # key -> alive
    relayed = [0]

    relay_key = None
    if args.relay:
        src, dst = (t.strip("/") for t in args.relay)
        relay_from = f"{args.domain}/{src}/{SCAN_DDS}/"
        relay_key = f"{args.domain}/{dst}/{SCAN_DDS}/{TS.hash_rihs01('sensor_msgs/msg/LaserScan')}"
        token = (
            f"@ros2_lv/{args.domain}/{session.zid()}/0/1/MP/%/%/lidar_driver/%{dst.replace('/', '%')}/"
            f"{SCAN_DDS}/{TS.hash_rihs01('sensor_msgs/msg/LaserScan')}/1:2:1,10:,:,:,,"
        )
        relay_token = session.liveliness().declare_token(token)
        relay_gid = xxhash.xxh3_128(token.encode()).intdigest().to_bytes(16, "little")
        relay_seq = [0]

    def on_sample(sample):
        key = str(sample.key_expr)
        payload = sample.payload.to_bytes()
        att = sample.attachment.to_bytes() if sample.attachment is not None else None
        with lock:
            samples.append((key, payload, att))
        if relay_key and key.startswith(relay_from):
            msg = TS.deserialize_cdr(payload, "sensor_msgs/msg/LaserScan")
            raw = bytes(TS.serialize_cdr(msg, "sensor_msgs/msg/LaserScan"))
            with lock:
                if relay_seq[0] == 0:
                    # What the bridge must drop and count: a LaserScan cut short, a String on the topic.
                    relay_seq[0] += 1
                    session.put(relay_key, raw[: len(raw) // 2], attachment=attachment(relay_seq[0], relay_gid))
                    wrong = f"{args.domain}/{dst}/{STRING_DDS}/{STRING_HASH}"
                    text = bytes(TS.serialize_cdr(TS.types["std_msgs/msg/String"](data="not a scan"), "std_msgs/msg/String"))
                    session.put(wrong, text, attachment=attachment(1, relay_gid))
                relay_seq[0] += 1
                seq = relay_seq[0]
            session.put(relay_key, raw, attachment=attachment(seq, relay_gid))
            relayed[0] += 1

    def on_token(sample):
        # Every token ever declared: by the summary, the run's have gone with it.
        if sample.kind == zenoh.SampleKind.PUT:
            with lock:
                tokens[str(sample.key_expr)] = True

    sub = session.declare_subscriber(f"{args.domain}/**", on_sample)
    lsub = session.liveliness().declare_subscriber(f"@ros2_lv/{args.domain}/**", on_token, history=True)
    print(f"ready {args.port}", flush=True)
    sys.stdin.read()
    with lock:
        recorded = list(samples)
        seen_tokens = dict(tokens)
    sub.undeclare()
    lsub.undeclare()

    topics = {}
    for key, payload, att in recorded:
        parts = key.split("/")
        if len(parts) < 4:
            continue
        dds, rihs, topic = parts[-2], parts[-1], "/" + "/".join(parts[1:-2])
        t = topics.setdefault(topic, {"type": TYPES.get(dds, dds), "hash": rihs, "count": 0,
                                      "bad_attachments": 0, "seqs": [], "gids": set(), "errors": 0,
                                      "last": None, "messages": []})
        t["count"] += 1
        if att is None or len(att) != 33 or att[16] != 16:
            t["bad_attachments"] += 1
        else:
            seq, stamp = struct.unpack("<qq", att[:16])
            t["seqs"].append(seq)
            t["gids"].add(att[17:].hex())
        name = TYPES.get(dds)
        if name is None:
            continue
        try:
            msg = TS.deserialize_cdr(payload, name)
        except Exception:  # the bridge's own sample that rosbags cannot read: counted, reported
            t["errors"] += 1
            continue
        t["messages"].append(summarise(name, msg))

    # A publisher's GID is the xxh3-128 of its token (rmw_zenoh's rule), checked here with xxhash.
    gid_of_token = {}
    for k in seen_tokens:
        parts = k.split("/")
        if len(parts) > 5 and parts[5] == "MP":
            gid = xxhash.xxh3_128(k.encode()).intdigest().to_bytes(16, "little").hex()
            gid_of_token[gid] = parts[9].replace("%", "/")
    out = {"tokens": sorted(seen_tokens), "relayed": relayed[0], "topics": {}}
    for topic, t in topics.items():
        msgs = t.pop("messages")
        seqs = t.pop("seqs")
        t["gids"] = sorted(t["gids"])
        t["gids_are_its_tokens"] = bool(t["gids"]) and all(gid_of_token.get(g) == topic for g in t["gids"])
        t["seq_in_order"] = seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
        t["first_seq"] = seqs[0] if seqs else None
        t["seq_gaps"] = (max(seqs) - min(seqs) + 1 - len(seqs)) if seqs else None
        t["first"] = msgs[0] if msgs else None
        t["last"] = msgs[-1] if msgs else None
        if t["type"] == "std_msgs/msg/String":
            t["distinct"] = [m["data"] for i, m in enumerate(msgs) if i == 0 or msgs[i - 1]["data"] != m["data"]]
        if t["type"] == "nav_msgs/msg/Odometry":
            d = 0.0
            for a, b in zip(msgs, msgs[1:]):
                d += ((b["x"] - a["x"]) ** 2 + (b["y"] - a["y"]) ** 2) ** 0.5
            t["distance_m"] = d
        if t["type"] == "nav_msgs/msg/OccupancyGrid":
            t["max_lethal_cells"] = max((m["lethal"] for m in msgs), default=0)
        if t["type"] == "geometry_msgs/msg/Twist":
            t["max_speed_mps"] = max((abs(m["vx"]) for m in msgs), default=0.0)
        if t["type"] == "nav_msgs/msg/Path":
            t["max_poses"] = max((m["poses"] for m in msgs), default=0)
        if t["type"] == "tf2_msgs/msg/TFMessage":
            t["frames"] = sorted({f"{p}->{c}" for m in msgs for p, c in m["pairs"]})
        out["topics"][topic] = t
    print(json.dumps(out), flush=True)


def stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def summarise(name, m):
    if name == "sensor_msgs/msg/LaserScan":
        return {"stamp_ns": stamp(m.header), "frame": m.header.frame_id, "beams": len(m.ranges),
                "angle_min": float(m.angle_min), "angle_max": float(m.angle_max),
                "angle_increment": float(m.angle_increment), "range_max": float(m.range_max)}
    if name == "nav_msgs/msg/Odometry":
        p = m.pose.pose.position
        return {"stamp_ns": stamp(m.header), "frame": m.header.frame_id, "child": m.child_frame_id,
                "x": p.x, "y": p.y, "qz": m.pose.pose.orientation.z, "qw": m.pose.pose.orientation.w,
                "v": m.twist.twist.linear.x}
    if name == "nav_msgs/msg/Path":
        return {"frame": m.header.frame_id, "poses": len(m.poses)}
    if name == "geometry_msgs/msg/Twist":
        return {"vx": m.linear.x, "wz": m.angular.z}
    if name == "nav_msgs/msg/OccupancyGrid":
        data = m.data
        return {"frame": m.header.frame_id, "width": m.info.width, "height": m.info.height,
                "resolution": float(m.info.resolution), "cells": len(data),
                "lethal": int((data == 100).sum()), "min": int(data.min()), "max": int(data.max())}
    if name == "tf2_msgs/msg/TFMessage":
        return {"pairs": [(t.header.frame_id, t.child_frame_id) for t in m.transforms]}
    if name == "std_msgs/msg/String":
        return {"data": m.data}
    return {}


if __name__ == "__main__":
    main()
