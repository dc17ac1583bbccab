"""Reads an MCAP file with Foxglove's `mcap` package (the independent reader) and prints one
JSON object: per topic its schema name and encoding, message encoding, message count (from
the file's own statistics and as read), first and last log time, whether log times never go
back, and the channel metadata; then the attitude series and the /tf rotations, and the
counts of valid heave. Used by tests/mcap.rs."""

import json
import sys

try:
    from mcap.reader import make_reader
except ImportError:
    sys.exit("mcap is not installed: pip install mcap (tests/clients/requirements.txt)")

path = sys.argv[1]
with open(path, "rb") as f:
    reader = make_reader(f)
    summary = reader.get_summary()
    if summary is None:
        sys.exit(f"{path}: no summary (not finished?)")
    stats = summary.statistics
    topics = {}
    for ch in summary.channels.values():
        schema = summary.schemas.get(ch.schema_id)
        topics[ch.topic] = {
            "schema": schema.name if schema else None,
            "schema_encoding": schema.encoding if schema else None,
            "schema_data": schema.data.decode() if schema else None,
            "message_encoding": ch.message_encoding,
            "metadata": dict(ch.metadata),
            "stat_count": stats.channel_message_counts.get(ch.id, 0),
            "count": 0,
            "first_ns": None,
            "last_ns": None,
            "monotone": True,
        }
    attitude, tf, motion_valid, stamps_ok = [], [], 0, True
    for schema, channel, message in reader.iter_messages(log_time_order=False):
        t = topics[channel.topic]
        t["count"] += 1
        if t["last_ns"] is not None and message.log_time < t["last_ns"]:
            t["monotone"] = False
        if t["first_ns"] is None:
            t["first_ns"] = message.log_time
        t["last_ns"] = message.log_time
        data = json.loads(message.data)
        if "time_unix_s" in data:
            # log time is the message's own time_unix_s, to the nanosecond's rounding
            stamps_ok &= abs(message.log_time - round(data["time_unix_s"] * 1e9)) <= 1000
        if channel.topic == "/attitude":
            attitude.append(
                [data["imu_time_s"], data["roll_deg"], data["pitch_deg"], data["yaw_deg"],
                 data["status"], message.log_time]
            )
        elif channel.topic == "/tf":
            r = data["rotation"]
            tf.append([r["x"], r["y"], r["z"], r["w"], data["parent_frame_id"],
                       data["child_frame_id"], data["timestamp"]["sec"] * 10**9
                       + data["timestamp"]["nsec"], message.log_time])
        elif channel.topic == "/motion":
            motion_valid += data["status"] == "valid"
    header = reader.get_header()
print(json.dumps({
    "profile": header.profile,
    "library": header.library,
    "message_count": stats.message_count,
    "topics": topics,
    "attitude": attitude,
    "tf": tf,
    "motion_valid": motion_valid,
    "stamps_match_time_unix_s": stamps_ok,
}))
