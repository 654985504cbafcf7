#!/usr/bin/env python3
"""Generates a VOCASET-test-sized evaluation set for bench/eval_bench.sh:
FaceFormer layout (vertices_npy/ at 60 fps, templates.pkl, regions.json with FLAME-sized regions)
and a prediction folder at 30 fps. 39 sequences of ~4 s, V = 5023 (FLAME).

    /usr/bin/python3 bench/make_eval_data.py OUT_DIR [--sequences 39] [--seconds 4]
"""
import argparse
import json
import os
import pickle

import numpy as np


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--sequences", type=int, default=39)
    ap.add_argument("--seconds", type=float, default=4.0)
    ap.add_argument("--vertices", type=int, default=5023)
    args = ap.parse_args()
    V = args.vertices
    rng = np.random.default_rng(0)
    data = os.path.join(args.out, "data")
    pred = os.path.join(args.out, "pred")
    os.makedirs(os.path.join(data, "vertices_npy"), exist_ok=True)
    os.makedirs(pred, exist_ok=True)
    subjects = ["FaceTalk_170809_00138_TA", "FaceTalk_170731_00024_TA"]
    templates = {s: (rng.standard_normal((V, 3)) * 0.05).astype(np.float32) for s in subjects}
    with open(os.path.join(data, "templates.pkl"), "wb") as f:
        pickle.dump(templates, f, protocol=2)
    perm = rng.permutation(V)
    lips = np.concatenate([perm[:250], perm[:4]])  # 254 entries, 250 unique, as FLAME's
    regions = {"lips": lips.tolist(), "forehead": perm[300:433].tolist(), "eye_region": perm[500:1251].tolist(),
               "face": perm[:1787].tolist()}
    with open(os.path.join(data, "regions.json"), "w") as f:
        json.dump({"regions": regions, "lip_pair": {"upper": 3533 % V, "lower": 3509 % V}}, f)
    n = 0
    for s in subjects:
        for k in range(21, 41):
            if n == args.sequences:
                break
            T = int(args.seconds * 60) + int(rng.integers(-20, 20))
            t = np.arange(T, dtype=np.float32)[:, None, None] / 60
            gt = templates[s][None] + 0.003 * np.sin(2 * np.pi * 2 * t + rng.uniform(0, 6, (1, V, 3)).astype(np.float32))
            gt = gt.astype(np.float32)
            Tp = (T + 1) // 2 + int(rng.integers(-1, 2))
            p = gt[::2][:Tp] + rng.standard_normal((min(Tp, (T + 1) // 2), V, 3)).astype(np.float32) * 0.001
            if p.shape[0] < Tp:
                p = np.concatenate([p, p[-1:].repeat(Tp - p.shape[0], 0)])
            sid = "%s_sentence%02d" % (s, k)
            np.save(os.path.join(data, "vertices_npy", sid + ".npy"), gt.reshape(T, -1))
            np.save(os.path.join(pred, sid + ".npy"), p.reshape(Tp, -1).astype(np.float32))
            n += 1
    print("wrote", n, "sequences to", args.out)


if __name__ == "__main__":
    main()
