#!/usr/bin/env python3
"""Where a profiled node's CPU goes, per frame: folded stacks (inferno-collapse-perf of `perf
script`) sorted into the stages of a frame by the functions on each stack, the first rule that
matches a stack (leaf first) naming its stage. perf's cpu-clock event weighs each sample by
the nanoseconds it stands for, and the folded counts are those weights, so over `--seconds` of a
camera at `--rate` they give CPU milliseconds per frame. Copies (memcpy/memmove leaves) are also
counted apart, by the stage they happen in; page faults (the kernel handing out fresh pages)
too.

    where_cpu_goes.py runs/profile/folded.txt --seconds 12 --rate 10 [--json FILE]
"""
import argparse
import json
import re
from collections import Counter

# (stage, pattern on one frame of a stack). Leaf-first: the first frame, from the leaf up, that
# matches any pattern names the stage, so a memcpy inside the DDS receive counts as receive.
RULES = [
    ("graphs (ONNX Runtime)", r"onnxruntime|Mlas|libonnxruntime|ort_backend|ort::session"),
    ("crop (sampling the boxes)", r"inn3d_model::crop"),
    ("heatmap decoding", r"inn3d_model::heatmap"),
    ("interpreter math, projection, pose", r"inn3d_model::(predict|camera|metric_pose|lifter|refine|hypotheses)"),
    ("track filter", r"inn3d_model::pose_filter|track_smoothing|inn3d_node::track"),
    ("DDS receive and fragment reassembly", r"rustdds::rtps::(message_receiver|reader|fragment)|rustdds::network::udp_listener|rustdds::rtps::message::|recvmsg|recvfrom|udp_recvmsg|__skb|ip_rcv|__netif"),
    ("deserialising (CDR)", r"cdr_encoding|deserializ|from_cdr|inn3d_msgs::.*de"),
    ("output messages (building)", r"inn3d_node::outputs|inn3d_node::overlay|inn3d_node::shm::results"),
    ("DDS publish", r"rustdds::(rtps::writer|dds::with_key::datawriter|dds::no_key::datawriter)|serializ|sendto|sendmsg|udp_send|ip_output|ip_finish"),
    ("DDS discovery and timers", r"rustdds::discovery|rustdds::dds::participant|mio::|epoll"),
    ("node loop and diagnostics", r"inn3d_node::"),
    ("allocator", r"mi_|mimalloc|malloc|free"),
]
COPY = re.compile(r"memcpy|memmove")
FAULT = re.compile(r"asm_exc_page_fault|do_user_addr_fault|handle_mm_fault")


def stage_of(frames):
    for frame in reversed(frames):
        for stage, pattern in RULES:
            if re.search(pattern, frame):
                return stage
    return "other (kernel, runtime, unknown)"


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("folded")
    ap.add_argument("--seconds", type=float, required=True)
    ap.add_argument("--rate", type=float, required=True)
    ap.add_argument("--json")
    args = ap.parse_args()
    stages, copies, faults, threads = Counter(), Counter(), Counter(), Counter()
    for line in open(args.folded):
        stack, _, count = line.rstrip("\n").rpartition(" ")
        if not stack:
            continue
        frames = stack.split(";")
        n = int(count)
        stage = stage_of(frames[1:])
        stages[stage] += n
        threads[frames[0]] += n
        if COPY.search(frames[-1]):
            copies[stage] += n
        if any(FAULT.search(f) for f in frames):
            faults[stage] += n
    frames = args.seconds * args.rate
    per_frame = lambda n: n / 1e6 / frames
    total = sum(stages.values())
    print(f"{args.seconds:g} s at {args.rate:g} frames/s: {per_frame(total):.1f} ms of CPU per frame\n")
    print("| stage | CPU ms per frame | share | of which memcpy/memmove | of which page faults |")
    print("|---|---|---|---|---|")
    for stage, n in stages.most_common():
        print(f"| {stage} | {per_frame(n):.2f} | {100 * n / total:.1f} % | {per_frame(copies[stage]):.2f} "
              f"| {per_frame(faults[stage]):.2f} |")
    print("\n| thread | CPU ms per frame |")
    print("|---|---|")
    for thread, n in threads.most_common():
        print(f"| {thread} | {per_frame(n):.2f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"seconds": args.seconds, "rate": args.rate,
                       "stages_ms_per_frame": {s: per_frame(n) for s, n in stages.items()},
                       "copies_ms_per_frame": {s: per_frame(n) for s, n in copies.items()},
                       "page_faults_ms_per_frame": {s: per_frame(n) for s, n in faults.items()},
                       "threads_ms_per_frame": {t: per_frame(n) for t, n in threads.items()}}, f, indent=1)


if __name__ == "__main__":
    main()
