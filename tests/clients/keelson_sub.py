"""A Keelson client for tests/keelson.rs: subscribes to Keelson keys over zenoh with the real
`keelson` SDK and `eclipse-zenoh`, and prints one JSON line per sample and per liveliness
token, decoded with the SDK's own functions (parse_pubsub_key, get_subject_schema, uncover,
decode_protobuf_payload_from_type_name). Prints {"ready": true} once subscribed, and exits
after --seconds. Installed by .ci/run (pip install keelson eclipse-zenoh).

    python3 keelson_sub.py --connect tcp/127.0.0.1:7447 --select 'rise/@v0/umv1/**' --seconds 20
"""

import argparse
import json
import sys
import threading
import time

import zenoh

import keelson

LOCK = threading.Lock()


def emit(obj):
    with LOCK:
        sys.stdout.write(json.dumps(obj) + "\n")
        sys.stdout.flush()


def on_sample(sample):
    key = str(sample.key_expr)
    try:
        parts = keelson.parse_pubsub_key(key)
        subject = parts["subject"]
        type_name = keelson.get_subject_schema(subject)
        _received_at, enclosed_at, payload = keelson.uncover(sample.payload.to_bytes())
        value = keelson.decode_protobuf_payload_from_type_name(payload, type_name)
        emit(
            {
                "key": key,
                "base_path": parts["base_path"],
                "entity_id": parts["entity_id"],
                "subject": subject,
                "source_id": parts["source_id"],
                "well_known": keelson.is_subject_well_known(subject),
                "type": type_name,
                "encoding": str(sample.encoding),
                "enclosed_at_ns": enclosed_at,
                "timestamp_ns": value.timestamp.ToNanoseconds(),
                "value": value.value,
            }
        )
    except Exception as e:  # reported, for the test to fail on
        emit({"key": key, "error": repr(e)})


def on_token(sample):
    if sample.kind == zenoh.SampleKind.PUT:
        key = str(sample.key_expr)
        try:
            parsed = keelson.parse_liveliness_key(key)
        except ValueError as e:
            parsed = {"error": repr(e)}
        emit({"liveliness": key, "parsed": parsed})


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--select", required=True)
    ap.add_argument("--seconds", type=float, required=True)
    args = ap.parse_args()

    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("listen/endpoints", "[]")
    conf.insert_json5("scouting/multicast/enabled", "false")
    with zenoh.open(conf) as session:
        sub = session.declare_subscriber(args.select, on_sample)
        tokens = session.liveliness().declare_subscriber(
            args.select, on_token, history=True
        )
        emit({"ready": True})
        time.sleep(args.seconds)
        sub.undeclare()
        tokens.undeclare()
    emit({"done": True})


if __name__ == "__main__":
    main()
