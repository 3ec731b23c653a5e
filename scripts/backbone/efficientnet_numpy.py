"""EfficientNet-Lite0 forward pass in numpy: the independent reference for inn3d's ONNX graph
of the same network (model/src/backbone/). Slow and plain on purpose.

The network (Tan & Le, EfficientNet-Lite: no squeeze-excitation, ReLU6, fixed stem and head):
TensorFlow "SAME" padding (a stride-2 layer on an even size pads one pixel at the end only),
batch norm with epsilon 1e-3, input (255 x - 127) / 128 for RGB x in [0, 1]. Parameter names
are those of the checkpoint (lukemelas/EfficientNet-PyTorch's layout).
"""

import numpy as np

# (repeats, kernel, first stride, expansion, in channels, out channels) per stage.
STAGES = [
    (1, 3, 1, 1, 32, 16),
    (2, 3, 2, 6, 16, 24),
    (2, 5, 2, 6, 24, 40),
    (3, 3, 2, 6, 40, 80),
    (3, 5, 1, 6, 80, 112),
    (4, 5, 2, 6, 112, 192),
    (1, 3, 1, 6, 192, 320),
]
BN_EPSILON = 1e-3


def _pad_same(x, k, s):
    _, h, w = x.shape
    ph = max((-(-h // s) - 1) * s + k - h, 0)
    pw = max((-(-w // s) - 1) * s + k - w, 0)
    return np.pad(x, ((0, 0), (ph // 2, ph - ph // 2), (pw // 2, pw - pw // 2)))


def _conv(x, w, stride, depthwise=False):
    k = w.shape[-1]
    x = _pad_same(x, k, stride)
    _, h, wd = x.shape
    oh, ow = (h - k) // stride + 1, (wd - k) // stride + 1
    win = np.lib.stride_tricks.sliding_window_view(x, (k, k), axis=(1, 2))[:, ::stride, ::stride][:, :oh, :ow]
    if depthwise:
        return np.einsum("chwij,cij->chw", win, w[:, 0], optimize=True)
    return np.einsum("chwij,ocij->ohw", win, w, optimize=True)


def _bn(weights, x, prefix):
    g, b = weights[prefix + ".weight"], weights[prefix + ".bias"]
    m, v = weights[prefix + ".running_mean"], weights[prefix + ".running_var"]
    scale = g / np.sqrt(v + BN_EPSILON)
    return x * scale[:, None, None] + (b - m * scale)[:, None, None]


def _relu6(x):
    return np.clip(x, 0.0, 6.0)


def logits(weights, image):
    """ImageNet logits (1000) of one RGB image `[3, H, W]` in [0, 1]."""
    x = (image.astype(np.float32) * 255.0 - 127.0) / 128.0
    x = _relu6(_bn(weights, _conv(x, weights["_conv_stem.weight"], 2), "_bn0"))
    block = 0
    for repeats, _k, stride, expansion, _cin, _cout in STAGES:
        for r in range(repeats):
            p = f"_blocks.{block}."
            s = stride if r == 0 else 1
            skip = x
            if expansion != 1:
                x = _relu6(_bn(weights, _conv(x, weights[p + "_expand_conv.weight"], 1), p + "_bn0"))
            x = _relu6(_bn(weights, _conv(x, weights[p + "_depthwise_conv.weight"], s, depthwise=True), p + "_bn1"))
            x = _bn(weights, _conv(x, weights[p + "_project_conv.weight"], 1), p + "_bn2")
            if s == 1 and skip.shape == x.shape:
                x = x + skip
            block += 1
    x = _relu6(_bn(weights, _conv(x, weights["_conv_head.weight"], 1), "_bn1"))
    return weights["_fc.weight"] @ x.mean(axis=(1, 2)) + weights["_fc.bias"]
