#!/usr/bin/env python3
"""Independent numpy references for tests/baselines/baselines_test.cpp.

    reference.py ridge OUTDIR       random X, Y, lambda → X.npy Y.npy W.npy (np.linalg.solve)
    reference.py pca OUTDIR         low-rank + noise X → X.npy ratio.npy vt.npy (np.linalg.svd)
    reference.py synth DATA OUTDIR  from a raw-VOCASET synth folder (pickle + numpy only):
        mean_offset.npy   mean over train frames G[::2] − template, pooled over subjects (V, 3)
        template_<subject>.npy  float32 template of each test subject
        frames.json       test id → round(len(audio) / sample_rate * 30)
    reference.py safetensors OUT    a valid safetensors file that is not a lipbench model
"""
import json
import os
import pickle
import struct
import sys

import numpy as np


def ridge(out):
    rng = np.random.default_rng(7)
    X = rng.standard_normal((50, 8))
    Y = X @ rng.standard_normal((8, 3)) + 0.1 * rng.standard_normal((50, 3))
    lam = 0.7
    W = np.linalg.solve(X.T @ X + lam * np.eye(8), X.T @ Y)
    np.save(os.path.join(out, "X.npy"), X)
    np.save(os.path.join(out, "Y.npy"), Y)
    np.save(os.path.join(out, "W.npy"), W)


def pca(out):
    rng = np.random.default_rng(11)
    basis = rng.standard_normal((6, 40))
    scales = np.array([10.0, 6.0, 4.0, 2.0, 1.0, 0.5])
    X = (rng.standard_normal((120, 6)) * scales) @ basis + 0.01 * rng.standard_normal((120, 40)) + 3.0
    Xc = X - X.mean(axis=0)
    _, s, vt = np.linalg.svd(Xc, full_matrices=False)
    np.save(os.path.join(out, "X.npy"), X)
    np.save(os.path.join(out, "ratio.npy"), s ** 2 / np.sum(s ** 2))
    np.save(os.path.join(out, "vt.npy"), vt)


def load(path):
    with open(path, "rb") as f:
        return pickle.load(f, encoding="latin1")


def synth(data, out):
    verts = np.load(os.path.join(data, "data_verts.npy"), mmap_mode="r")
    idx = load(os.path.join(data, "subj_seq_to_idx.pkl"))
    tmpl = load(os.path.join(data, "templates.pkl"))
    audio = load(os.path.join(data, "raw_audio_fixed.pkl"))
    splits = json.load(open(os.path.join(data, "splits.json")))

    def ids(split):
        rule = splits[split]
        lo, hi = rule["sentences"]
        for s in rule["subjects"]:
            for n in range(lo, hi + 1):
                sent = "sentence%02d" % n
                if sent in idx[s]:
                    yield s, sent

    total = np.zeros(tmpl[next(iter(tmpl))].shape, dtype=np.float64)
    count = 0
    for s, sent in ids("train"):
        frames = idx[s][sent]
        rows = [frames[k] for k in sorted(frames)]
        g = np.asarray(verts[rows], dtype=np.float64)[::2]
        total += (g - np.asarray(tmpl[s], dtype=np.float32).astype(np.float64)).sum(axis=0)
        count += g.shape[0]
    np.save(os.path.join(out, "mean_offset.npy"), total / count)
    frames = {}
    for s, sent in ids("test"):
        np.save(os.path.join(out, "template_%s.npy" % s), np.asarray(tmpl[s], dtype=np.float32))
        a = audio[s][sent]
        frames["%s_%s" % (s, sent)] = int(round(len(a["audio"]) / a["sample_rate"] * 30))
    json.dump(frames, open(os.path.join(out, "frames.json"), "w"))


def safetensors(out):
    data = np.arange(6, dtype="<f4").tobytes()
    header = json.dumps({"__metadata__": {"format": "pt"},
                         "w": {"dtype": "F32", "shape": [2, 3], "data_offsets": [0, len(data)]}}).encode()
    header += b" " * (-len(header) % 8)
    with open(out, "wb") as f:
        f.write(struct.pack("<Q", len(header)) + header + data)


if __name__ == "__main__":
    cmd = sys.argv[1]
    if cmd == "ridge":
        ridge(sys.argv[2])
    elif cmd == "pca":
        pca(sys.argv[2])
    elif cmd == "synth":
        synth(sys.argv[2], sys.argv[3])
    elif cmd == "safetensors":
        safetensors(sys.argv[2])
    else:
        sys.exit("unknown command " + cmd)
