"""An independent iceoryx2 peer (the PyPI `iceoryx2` binding): reads the processed frames that
inn3d_node republishes on an iceoryx2 service, using only the layout the README documents (its
own ctypes and numpy definitions, nothing from our Rust code), and writes what it read as JSON.

    iceoryx2_peer.py SERVICE FRAMES OUT.json [TIMEOUT_S]

Pixels and records are read in place (numpy over the sample's memory view); the JSON carries the
header fields, every object's record, and per frame the sum of its pixel bytes.
"""

import ctypes
import json
import sys
import time

import numpy as np

import iceoryx2 as iox2

MAX_KEYPOINTS = 16
MAX_ALPHA = 8


class FrameHeader(ctypes.Structure):
    _fields_ = [
        ("stamp_sec", ctypes.c_int32),
        ("stamp_nanosec", ctypes.c_uint32),
        ("sequence", ctypes.c_uint64),
        ("width", ctypes.c_uint32),
        ("height", ctypes.c_uint32),
        ("step", ctypes.c_uint32),
        ("encoding", ctypes.c_uint32),
        ("frame_id", ctypes.c_char * 64),
    ]

    @staticmethod
    def type_name() -> str:
        return "inn3d::FrameHeader"


class ResultsHeader(ctypes.Structure):
    _fields_ = [
        ("frame", FrameHeader),
        ("num_objects", ctypes.c_uint32),
        ("record_size", ctypes.c_uint32),
        ("pixels_offset", ctypes.c_uint64),
        ("pixels_len", ctypes.c_uint64),
        ("inference_ms", ctypes.c_double),
        ("category", ctypes.c_char * 32),
    ]

    @staticmethod
    def type_name() -> str:
        return "inn3d::ResultsHeader"


# ObjectRecord as a numpy structured type (README table: offsets in bytes).
RECORD = np.dtype(
    {
        "names": [
            "track_id", "num_keypoints", "num_alpha", "metric", "visible_mask", "category_index", "detection_score",
            "confidence", "bbox", "position", "orientation", "inv_focal", "keypoints_2d", "scores",
            "points_3d", "alpha", "detection_id",
        ],
        "formats": [
            "<u4", "<u4", "<u4", "<u4", "<u4", "<u4", "<f8", "<f8", ("<f8", 4), ("<f8", 3), ("<f8", 4), "<f8",
            ("<f8", (MAX_KEYPOINTS, 2)), ("<f8", MAX_KEYPOINTS), ("<f8", (MAX_KEYPOINTS, 3)),
            ("<f8", MAX_ALPHA), "S32",
        ],
        "offsets": [0, 4, 8, 12, 16, 20, 24, 32, 40, 72, 96, 128, 136, 392, 520, 904, 968],
        "itemsize": 1000,
    }
)
ENCODINGS = {1: "rgb8", 2: "bgr8", 3: "rgba8", 4: "bgra8", 5: "mono8"}
CHANNELS = {1: 3, 2: 3, 3: 4, 4: 4, 5: 1}


def open_service(node, name: str, timeout: float):
    """Opens the node's service (never creates it: the node does, with its settings)."""
    deadline = time.monotonic() + timeout
    while True:
        try:
            return (
                node.service_builder(iox2.ServiceName.new(name))
                .publish_subscribe(iox2.Slice[ctypes.c_uint8])
                .user_header(ResultsHeader)
                .open()
            )
        except Exception:  # not there yet
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def read(sample) -> dict:
    header = sample.user_header().contents
    frame = header.frame
    assert header.record_size == RECORD.itemsize, (header.record_size, RECORD.itemsize)
    view = sample.payload().as_memory_view()
    records = np.frombuffer(view, dtype=RECORD, count=header.num_objects, offset=0)
    pixels = np.frombuffer(view, dtype=np.uint8, count=header.pixels_len, offset=header.pixels_offset)
    assert pixels.size == frame.step * frame.height
    rows = pixels.reshape(frame.height, frame.step)[:, : frame.width * CHANNELS[frame.encoding]]
    objects = []
    for r in records:
        n = int(r["num_keypoints"])
        objects.append(
            {
                "track_id": int(r["track_id"]),
                "category": header.category.decode().split(",")[int(r["category_index"])],
                "detection_id": r["detection_id"].split(b"\0")[0].decode(),
                "metric": int(r["metric"]),
                "visible_mask": int(r["visible_mask"]),
                "confidence": float(r["confidence"]),
                "bbox": r["bbox"].tolist(),
                "position": r["position"].tolist(),
                "orientation": r["orientation"].tolist(),
                "keypoints_2d": r["keypoints_2d"][:n].tolist(),
                "scores": r["scores"][:n].tolist(),
                "points_3d": r["points_3d"][:n].tolist(),
                "alpha": r["alpha"][: int(r["num_alpha"])].tolist(),
            }
        )
    return {
        "stamp": [frame.stamp_sec, frame.stamp_nanosec],
        "sequence": frame.sequence,
        "width": frame.width,
        "height": frame.height,
        "step": frame.step,
        "encoding": ENCODINGS.get(frame.encoding, f"code {frame.encoding}"),
        "frame_id": frame.frame_id.decode(),
        "category": header.category.decode(),
        "pixel_sum": int(rows.sum(dtype=np.uint64)),
        "objects": objects,
    }


def main() -> None:
    service_name, frames, out = sys.argv[1], int(sys.argv[2]), sys.argv[3]
    timeout = float(sys.argv[4]) if len(sys.argv) > 4 else 60.0
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    node = iox2.NodeBuilder.new().create(iox2.ServiceType.Ipc)
    service = open_service(node, service_name, timeout)
    subscriber = service.subscriber_builder().create()
    print("iceoryx2_peer: subscribed", flush=True)
    got = []
    deadline = time.monotonic() + timeout
    while len(got) < frames and time.monotonic() < deadline:
        sample = subscriber.receive()
        if sample is None:
            time.sleep(0.002)
            continue
        got.append(read(sample))
        sample.delete()
    with open(out, "w") as f:
        json.dump(got, f)
    print(f"iceoryx2_peer: {len(got)} frame(s)", flush=True)


if __name__ == "__main__":
    main()
