#!/usr/bin/env python3
"""Inputs of bench/adapt_bench.sh: a full-size motion decoder (feature_dim 64, V = 5023 → 15069
outputs, random weights at the scale of a trained model) as a lipbench model file holding only the
motion-decoder tensors, and 4 reference sequences of 4 s (120 frames at 30 fps): viseme features
and aligned ground-truth offsets (meters), plus 2 validation sequences of the same size, as the npz that `lipbench adapt --features-npz` and
tools/reference_adapt.py --features read.
    make_adapt_bench.py WORK_DIR [REFS]     (REFS reference sequences, default 4; bench/adapt_sweep_cost.sh)
"""
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools", "fixtures"))
import adapt_fixtures  # noqa: E402  (its safetensors writer and target generator)


def main():
    work = sys.argv[1]
    os.makedirs(work, exist_ok=True)
    refs = int(sys.argv[2]) if len(sys.argv) > 2 else 4
    fd, V, frames = 64, 5023, [120] * (refs + 2)  # the references + 2 validation sequences
    dec, obj, style0, seqs = adapt_fixtures.make_case(2024, fd, V, frames)
    tensors = dict(dec)
    tensors["obj_vector.weight"] = obj
    cfg = {"feature_dim": fd, "vertice_dim": 3 * V, "num_identity_classes": 8, "leaky_slope": 0.01}
    adapt_fixtures.write_safetensors(os.path.join(work, "decoder.safetensors"), tensors,
                                     {"format": "lipbench-imitator-v1", "config": json.dumps(cfg)})
    feats = {}
    for i, (X, Y) in enumerate(seqs[:refs]):
        feats[f"features_{i}"] = X
        feats[f"offsets_{i}"] = Y
    for i, (X, Y) in enumerate(seqs[refs:]):  # the official protocol's held-out sentences (19, 20)
        feats[f"val_features_{i}"] = X
        feats[f"val_offsets_{i}"] = Y
    np.savez(os.path.join(work, "features.npz"), **feats)
    print("wrote", work)


if __name__ == "__main__":
    main()
