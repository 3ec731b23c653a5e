#!/usr/bin/env python3
"""An independent CDR serializer for the interop test: the PyPI `rosbags` typestores of Jazzy
and Humble.

Reads JSON lines {"type": "pkg/msg/Name", "value": {...}, "cdr": "hex"} on stdin, where value
is the serde JSON of the Rust message and cdr the Rust CDR bytes. Writes one JSON line per
input: {"jazzy": {"cdr": hex of rosbags' serialization of value, "roundtrip": hex of rosbags'
deserialize(Rust bytes) re-serialized}, "humble": {the same with the Humble typestore}}.
"""
import json
import pathlib
import sys

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

HERE = pathlib.Path(__file__).parent
extra = {}
for path in sorted((HERE / "vision_msgs").glob("*.msg")):
    extra.update(get_types_from_msg(path.read_text(), f"vision_msgs/msg/{path.stem}"))
for path in sorted((HERE.parent / "ros" / "inn3d_msgs" / "msg").glob("*.msg")):
    text = path.read_text().replace("ObjectKeypoints[]", "inn3d_msgs/ObjectKeypoints[]").replace(
        "Skeleton3D[]", "inn3d_msgs/Skeleton3D[]")
    extra.update(get_types_from_msg(text, f"inn3d_msgs/msg/{path.stem}"))
stores = {"jazzy": get_typestore(Stores.ROS2_JAZZY), "humble": get_typestore(Stores.ROS2_HUMBLE)}
for store in stores.values():
    store.register(extra)

NUMPY = {"uint8": np.uint8, "int8": np.int8, "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32,
         "int32": np.int32, "uint64": np.uint64, "int64": np.int64, "float32": np.float32,
         "float64": np.float64, "bool": np.bool_, "byte": np.uint8, "char": np.uint8}


def build(store, typename, value):
    cls = store.types[typename]
    _, fields = store.fielddefs[typename]
    args = {}
    for name, (kind, desc) in fields:
        v = value[name]
        if kind == Nodetype.BASE:
            args[name] = v
        elif kind == Nodetype.NAME:
            args[name] = build(store, desc, v)
        else:  # ARRAY or SEQUENCE
            (inner_kind, inner_desc), _ = desc
            if inner_kind == Nodetype.BASE and inner_desc[0] in NUMPY:
                args[name] = np.array(v, dtype=NUMPY[inner_desc[0]])
            elif inner_kind == Nodetype.BASE:
                args[name] = list(v)
            else:
                args[name] = [build(store, inner_desc, x) for x in v]
    return cls(**args)


def answer(store, typename, value, cdr):
    ours = store.serialize_cdr(build(store, typename, value), typename)
    again = store.serialize_cdr(store.deserialize_cdr(cdr, typename), typename)
    return {"cdr": bytes(ours).hex(), "roundtrip": bytes(again).hex()}


for line in sys.stdin:
    req = json.loads(line)
    cdr = bytes.fromhex(req["cdr"])
    print(json.dumps({name: answer(store, req["type"], req["value"], cdr) for name, store in stores.items()}), flush=True)
