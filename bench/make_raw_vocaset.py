#!/usr/bin/env python3
"""A raw-VOCASET-layout dataset of a given size (data_verts.npy (N, 5023, 3) float32 written with
numpy's open_memmap, subj_seq_to_idx.pkl, templates.pkl, regions.json) plus predictions at 30 fps
for every sequence, for the memory benchmark bench/raw_rss.sh. Never committed: generated.

    /usr/bin/python3 bench/make_raw_vocaset.py OUT_DIR [--gb 2]
"""
import argparse
import json
import os
import pickle

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--gb", type=float, default=2.0)
    args = ap.parse_args()
    V, T = 5023, 240
    frame_bytes = V * 3 * 4
    n_seq = int(args.gb * 2**30 / (T * frame_bytes))
    subjects = ["FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA", "FaceTalk_170809_00138_TA",
                "FaceTalk_170731_00024_TA"]
    raw = os.path.join(args.out, "raw")
    pred = os.path.join(args.out, "pred")
    os.makedirs(raw, exist_ok=True)
    os.makedirs(pred, exist_ok=True)
    rng = np.random.default_rng(0)
    templates = {s: (rng.standard_normal((V, 3)) * 0.05).astype(np.float32) for s in subjects}
    dv = np.lib.format.open_memmap(os.path.join(raw, "data_verts.npy"), mode="w+", dtype="<f4",
                                   shape=(n_seq * T, V, 3))
    idx = {}
    phase = rng.uniform(0, 6, (1, V, 3)).astype(np.float32)
    t = (np.arange(T, dtype=np.float32) / 60)[:, None, None]
    for k in range(n_seq):
        s = subjects[k % len(subjects)]
        q = "sentence%02d" % (k // len(subjects) + 1)
        seq = templates[s][None] + 0.003 * np.sin(2 * np.pi * (1 + k % 5) * t + phase)
        dv[k * T:(k + 1) * T] = seq
        idx.setdefault(s, {})[q] = {f: k * T + f for f in range(T)}
        np.save(os.path.join(pred, "%s_%s.npy" % (s, q)), (seq[::2] + 0.001).reshape(T // 2, -1))
    dv.flush()
    del dv
    with open(os.path.join(raw, "subj_seq_to_idx.pkl"), "wb") as f:
        pickle.dump(idx, f, protocol=2)
    with open(os.path.join(raw, "templates.pkl"), "wb") as f:
        pickle.dump(templates, f, protocol=2)
    perm = rng.permutation(V)
    with open(os.path.join(raw, "regions.json"), "w") as f:
        json.dump({"regions": {"lips": perm[:250].tolist(), "forehead": perm[300:433].tolist(),
                               "eye_region": perm[500:1251].tolist()}}, f)
    print("wrote %d sequences (%.2f GB data_verts) to %s" % (n_seq, n_seq * T * frame_bytes / 1e9, args.out))


if __name__ == "__main__":
    main()
