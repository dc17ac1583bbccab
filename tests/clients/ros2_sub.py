#!/usr/bin/env python3
"""A ROS 2 subscriber as rmw_zenoh's wire carries it, for the `ros2` integration test.

Subscribes with eclipse-zenoh on one endpoint (peer, no scouting, no listening) to a key
expression, deserialises each payload with rosbags' CDR codec as sensor_msgs/msg/Imu,
decodes the attachment with zenoh's own deserializer (int64, int64, list of uint8), lists the
@ros2_lv liveliness tokens, and has rosbags compute the RIHS01 type hashes. Prints one JSON
object a line: {"hashes": ...}, then {"tokens": [...]}, then {"sample": ...} per sample, then
{"done": n}. Exits 0 after --count samples, 1 on timeout.

Installed by .ci/run: pip install eclipse-zenoh==1.10.2 rosbags==0.11.9
"""

import argparse
import json
import queue
import sys
import time

import zenoh
import zenoh.ext as zext
from rosbags.typesys import Stores, get_typestore

IMU = "sensor_msgs/msg/Imu"


def session(endpoint):
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("listen/endpoints", "[]")
    c.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(c)


def emit(obj):
    print(json.dumps(obj), flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True, help="tcp/127.0.0.1:PORT")
    ap.add_argument("--key", required=True, help="key expression to subscribe to")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--timeout", type=float, default=30.0)
    a = ap.parse_args()

    stores = {"jazzy": get_typestore(Stores.ROS2_JAZZY), "kilted": get_typestore(Stores.ROS2_KILTED)}
    emit({"hashes": {name: {t: ts.hash_rihs01(t) for t in (IMU, "std_msgs/msg/String")}
                     for name, ts in stores.items()}})
    ts = stores["jazzy"]

    got = queue.Queue()
    with session(a.connect) as s:
        sub = s.declare_subscriber(a.key, lambda sample: got.put(sample))
        deadline = time.monotonic() + a.timeout
        tokens = []
        # The daemon may still be declaring: ask until both of its tokens are there.
        while time.monotonic() < deadline:
            tokens = [str(r.ok.key_expr) for r in s.liveliness().get(f"@ros2_lv/{a.domain}/**")
                      if r.ok is not None]
            if any("/MP/" in t for t in tokens) and any("/NN/" in t for t in tokens):
                break
            time.sleep(0.2)
        emit({"tokens": sorted(tokens)})
        n = 0
        while n < a.count:
            left = deadline - time.monotonic()
            if left <= 0:
                emit({"timeout": n})
                return 1
            try:
                sample = got.get(timeout=left)
            except queue.Empty:
                continue
            raw = sample.payload.to_bytes()
            m = ts.deserialize_cdr(raw, IMU)
            att = sample.attachment
            seq, ts_ns, gid = zext.z_deserialize(tuple[zext.Int64, zext.Int64, list[zext.UInt8]], att)
            emit({"sample": {
                "key": str(sample.key_expr),
                "encoding": str(sample.encoding),
                "cdr_header": raw[:4].hex(),
                "len": len(raw),
                "attachment_len": len(att.to_bytes()),
                "seq": seq,
                "source_timestamp_ns": ts_ns,
                "gid": bytes(gid).hex(),
                "stamp": [m.header.stamp.sec, m.header.stamp.nanosec],
                "frame_id": m.header.frame_id,
                "orientation": [m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w],
                "orientation_covariance": [float(v) for v in m.orientation_covariance],
                "angular_velocity": [m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z],
                "angular_velocity_covariance": [float(v) for v in m.angular_velocity_covariance],
                "linear_acceleration": [m.linear_acceleration.x, m.linear_acceleration.y,
                                        m.linear_acceleration.z],
                "linear_acceleration_covariance": [float(v) for v in m.linear_acceleration_covariance],
            }})
            n += 1
        sub.undeclare()
    emit({"done": n})
    return 0


if __name__ == "__main__":
    sys.exit(main())
