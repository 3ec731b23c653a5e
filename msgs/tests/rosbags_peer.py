#!/usr/bin/env python3
"""An independent CDR serializer for the interop test: the PyPI `rosbags` typestores of Jazzy
and Humble.

Reads JSON lines {"type": "pkg/msg/Name", "value": {...}, "cdr": "hex"} on stdin, where value
is the serde JSON of the Rust message and cdr the Rust CDR bytes. Writes one JSON line per
input: {"jazzy": {"cdr": hex of rosbags' serialization of value, "roundtrip": hex of rosbags'
deserialize(Rust bytes) re-serialized}, "humble": {the same with the Humble typestore}}.
"""
import json
import sys

from ros_types import build, typestore

stores = {"jazzy": typestore("jazzy"), "humble": typestore("humble")}


def answer(store, typename, value, cdr):
    ours = store.serialize_cdr(build(store, typename, value), typename)
    again = store.serialize_cdr(store.deserialize_cdr(cdr, typename), typename)
    return {"cdr": bytes(ours).hex(), "roundtrip": bytes(again).hex()}


for line in sys.stdin:
    req = json.loads(line)
    cdr = bytes.fromhex(req["cdr"])
    print(json.dumps({name: answer(store, req["type"], req["value"], cdr) for name, store in stores.items()}), flush=True)
