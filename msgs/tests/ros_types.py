"""The message definitions the Python peers of the tests share: the PyPI `rosbags` typestore of
a ROS 2 distribution, with vision_msgs (msgs/tests/vision_msgs, not in rosbags) and our own
inn3d_msgs registered from their `.msg` files, and messages built from the serde JSON of our
Rust structs (field names as in the .msg files)."""
import pathlib

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

MSGS = pathlib.Path(__file__).resolve().parents[1]
NUMPY = {"uint8": np.uint8, "int8": np.int8, "uint16": np.uint16, "int16": np.int16, "uint32": np.uint32,
         "int32": np.int32, "uint64": np.uint64, "int64": np.int64, "float32": np.float32,
         "float64": np.float64, "bool": np.bool_, "byte": np.uint8, "char": np.uint8}


def typestore(distro):
    store = get_typestore({"jazzy": Stores.ROS2_JAZZY, "humble": Stores.ROS2_HUMBLE}[distro])
    extra = {}
    for path in sorted((MSGS / "tests/vision_msgs").glob("*.msg")):
        extra.update(get_types_from_msg(path.read_text(), f"vision_msgs/msg/{path.stem}"))
    for path in sorted((MSGS / "ros/inn3d_msgs/msg").glob("*.msg")):
        # Same-package names are relative in a .msg file; the parser wants them qualified.
        text = path.read_text().replace("ObjectKeypoints[]", "inn3d_msgs/ObjectKeypoints[]")
        text = text.replace("Skeleton3D[]", "inn3d_msgs/Skeleton3D[]")
        extra.update(get_types_from_msg(text, f"inn3d_msgs/msg/{path.stem}"))
    store.register(extra)
    return store


def build(store, typename, value):
    """The rosbags message of `typename` from the serde JSON of our Rust message."""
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
