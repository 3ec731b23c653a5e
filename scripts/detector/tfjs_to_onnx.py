"""A TF.js graph model (model.json + weight shards) as ONNX, through TensorFlow and tf2onnx.

TF.js keeps the graph as a GraphDef in JSON and the weights apart, in shards described by a
manifest (float16-quantized here). The GraphDef is parsed with protobuf's json_format, each weight
becomes the value of its Const node, and tf2onnx converts the graph (constant-folded by TensorFlow's
optimiser first). tensorflowjs' own converter does not go this way (TF.js -> TensorFlow) for graph
models, and pulls JAX and TF Decision Forests besides.

Weights stored as float16 in TF.js are stored as float16 in the ONNX file too (FLOAT16
initializers, each cast to float32 once in the graph, as `inn3d fp16` writes them): lossless, and
half the file.

The input size is a choice: NanoDet-m was trained at 416, and is fully convolutional.

    python tfjs_to_onnx.py MODEL_JSON OUT_ONNX SIZE
"""

import json
import os
import re
import sys

import numpy as np
import tensorflow as tf
import onnx
import tf2onnx
from onnx import TensorProto, helper, numpy_helper
from google.protobuf import json_format
from tensorflow.core.framework import graph_pb2

OPSET = 13

DTYPES = {"float32": np.float32, "int32": np.int32, "bool": np.bool_, "uint8": np.uint8}


def read_weights(model_json, directory):
    """{name: array} from the manifest's shards, dequantized to each weight's original dtype."""
    weights = {}
    for group in model_json["weightsManifest"]:
        data = b"".join(open(os.path.join(directory, p), "rb").read() for p in group["paths"])
        offset = 0
        for w in group["weights"]:
            shape = w["shape"]
            count = int(np.prod(shape)) if shape else 1
            q = w.get("quantization")
            if q is None:
                dtype = DTYPES[w["dtype"]]
                size = count * np.dtype(dtype).itemsize
                value = np.frombuffer(data, dtype, count, offset)
            elif q["dtype"] == "float16":
                size = count * 2
                value = np.frombuffer(data, np.float16, count, offset).astype(np.float32)
            elif q["dtype"] in ("uint8", "uint16"):
                qtype = np.uint8 if q["dtype"] == "uint8" else np.uint16
                size = count * np.dtype(qtype).itemsize
                raw = np.frombuffer(data, qtype, count, offset).astype(np.float32)
                value = raw * q["scale"] + q["min"]
            else:
                raise SystemExit(f"weight {w['name']}: quantization {q} not handled")
            weights[w["name"]] = value.reshape(shape)
            offset += size
        if offset != len(data):
            raise SystemExit(f"manifest covers {offset} of {len(data)} bytes")
    return weights


def graph_def(model_json, weights, size):
    """The GraphDef with every Const node given its weight, at a size x size input: the NCHW
    placeholder resized, and the constant output sizes of the upsampling layers scaled with it (the
    network is otherwise fully convolutional; its reshapes are [1, C, -1])."""
    topology = dict(model_json["modelTopology"])
    topology.pop("versions", None)
    topology.pop("library", None)
    gd = json_format.ParseDict(topology, graph_pb2.GraphDef(), ignore_unknown_fields=True)
    weights = dict(weights)
    for node in gd.node:
        if node.op == "Placeholder":
            dims = node.attr["shape"].shape.dim
            trained = dims[2].size
            dims[2].size = size
            dims[3].size = size
    for node in gd.node:
        if node.op.startswith("Resize"):
            out_size = weights[node.input[1]]
            if np.any(out_size * size % trained):
                raise SystemExit(f"{node.name}: output size {out_size} does not scale to a {size} input")
            weights[node.input[1]] = out_size * size // trained
    filled = 0
    for node in gd.node:
        if node.op == "Const" and node.name in weights:
            dtype = tf.dtypes.as_dtype(node.attr["dtype"].type).as_numpy_dtype
            value = weights[node.name].astype(dtype)
            node.attr["value"].tensor.CopyFrom(tf.make_tensor_proto(value, shape=value.shape))
            filled += 1
    missing = [n.name for n in gd.node if n.op == "Const" and not n.attr["value"].tensor.ByteSize()]
    print(f"weights: {filled} Const nodes filled, {len(missing)} without a value: {missing[:5]}")
    return gd


def float16_weights(model):
    """Stores the float32 initializers that were float16 in TF.js (tf2onnx keeps their names or
    folds them into new ones: every float32 initializer of 1,024 values or more whose values are
    all exact in float16 is taken) as FLOAT16 with a Cast."""
    graph = model.graph
    kept, casts, converted = [], [], 0
    for init in graph.initializer:
        value = numpy_helper.to_array(init)
        half = value.astype(np.float16)
        if init.data_type == TensorProto.FLOAT and value.size >= 1024 and np.array_equal(half.astype(np.float32), value):
            stored = numpy_helper.from_array(half, init.name + "_float16")
            kept.append(stored)
            casts.append(helper.make_node("Cast", [stored.name], [init.name], to=TensorProto.FLOAT, name=init.name + "_cast"))
            converted += 1
        else:
            kept.append(init)
    del graph.initializer[:]
    graph.initializer.extend(kept)
    nodes = casts + list(graph.node)
    del graph.node[:]
    graph.node.extend(nodes)
    print(f"float16: {converted} initializers stored as FLOAT16")
    return model


def canonical_names(model):
    """Renames the tensors tf2onnx numbered (`name__123`: its counters follow set iteration,
    which differs between runs) in the order the graph first uses them, and sorts the
    initializers, so that one input gives one file, byte for byte."""
    graph = model.graph
    numbered = re.compile(r"^(.*)__\d+$")
    order = []
    for node in graph.node:
        order.extend(list(node.input) + list(node.output))
    order.extend(sorted(i.name for i in graph.initializer))
    renames, counts = {}, {}
    for name in order:
        m = numbered.match(name)
        if m and name not in renames:
            counts[m.group(1)] = counts.get(m.group(1), 0) + 1
            renames[name] = f"{m.group(1)}__{counts[m.group(1)]}"
    node_counts = {}
    for node in graph.node:
        node.input[:] = [renames.get(n, n) for n in node.input]
        node.output[:] = [renames.get(n, n) for n in node.output]
        m = numbered.match(node.name)
        if m:
            node_counts[m.group(1)] = node_counts.get(m.group(1), 0) + 1
            node.name = f"{m.group(1)}__{node_counts[m.group(1)]}"
    for init in graph.initializer:
        init.name = renames.get(init.name, init.name)
    inits = sorted(graph.initializer, key=lambda i: i.name)
    del graph.initializer[:]
    graph.initializer.extend(inits)
    return model


def main():
    model_path, out_path, size = sys.argv[1], sys.argv[2], int(sys.argv[3])
    model_json = json.load(open(model_path))
    weights = read_weights(model_json, os.path.dirname(model_path))
    gd = graph_def(model_json, weights, size)
    signature = model_json["signature"]
    inputs = sorted(signature["inputs"])
    outputs = sorted(signature["outputs"])
    shapes = {name: [1, 3, size, size] for name in inputs}
    model_proto, _ = tf2onnx.convert.from_graph_def(
        gd, input_names=inputs, output_names=outputs, opset=OPSET, shape_override=shapes
    )
    model_proto = float16_weights(canonical_names(model_proto))
    onnx.checker.check_model(model_proto)
    onnx.save(model_proto, out_path)
    print(f"{out_path}: inputs {inputs}, outputs {outputs}, {len(model_proto.graph.node)} nodes, opset {OPSET}")


if __name__ == "__main__":
    main()
