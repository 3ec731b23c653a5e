#!/usr/bin/env python3
"""Reads a bag with an independent reader, the PyPI `rosbags` AnyReader, using only the message
definitions stored in the bag (the empty typestore knows no types, so every schema we wrote must
parse), deserializes every message, and prints {topic: {"type", "count", "frame_ids"}} as JSON.

    read_bag.py BAG
"""
import json
import pathlib
import sys

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

summary = {}
store = get_typestore(Stores.EMPTY)
with AnyReader([pathlib.Path(sys.argv[1])], default_typestore=store) as reader:
    for connection, _, raw in reader.messages():
        msg = reader.deserialize(raw, connection.msgtype)
        entry = summary.setdefault(connection.topic, {"type": connection.msgtype, "count": 0, "frame_ids": []})
        entry["count"] += 1
        header = getattr(msg, "header", None)
        if header is not None and header.frame_id not in entry["frame_ids"]:
            entry["frame_ids"].append(header.frame_id)
print(json.dumps(summary))
