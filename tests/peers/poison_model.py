#!/usr/bin/env python3
"""Copies a model directory and sets the largest float weight of its interpreter.onnx to NaN, so
every object's output is non-finite: the node must count and skip, not crash.

    poison_model.py SRC_DIR DST_DIR
"""
import pathlib
import shutil
import sys

import numpy as np
import onnx
from onnx import numpy_helper

src, dst = map(pathlib.Path, sys.argv[1:3])
shutil.copytree(src, dst, dirs_exist_ok=True)
model = onnx.load(dst / "interpreter.onnx")
floats = [i for i in model.graph.initializer if i.data_type == onnx.TensorProto.FLOAT]
target = max(floats, key=lambda i: np.prod(i.dims))
weights = numpy_helper.to_array(target).copy()
weights[...] = np.nan
target.CopyFrom(numpy_helper.from_array(weights, target.name))
onnx.save(model, dst / "interpreter.onnx")
print(f"poisoned {target.name} {list(target.dims)}")
