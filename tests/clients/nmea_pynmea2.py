"""Reads NMEA 0183 sentences on stdin, one per line, and parses each with pynmea2 (checksum
checked: a bad one is an error). Prints one JSON object per sentence: the talker, the
sentence type and the fields pynmea2 gives, or the error. Used by tests/outputs.rs."""

import json
import sys

try:
    import pynmea2
except ImportError:
    sys.exit("pynmea2 is not installed: pip install pynmea2 (.ci/run installs it)")

for line in sys.stdin:
    line = line.strip()
    if not line:
        continue
    try:
        msg = pynmea2.parse(line, check=True)
    except pynmea2.ParseError as e:
        print(json.dumps({"line": line, "error": str(e)}))
        continue
    out = {"line": line, "class": type(msg).__name__, "data": list(msg.data)}
    if isinstance(msg, pynmea2.ProprietarySentence):
        out["manufacturer"] = msg.manufacturer
    else:
        out["talker"] = msg.talker
        out["type"] = msg.sentence_type
    print(json.dumps(out))
