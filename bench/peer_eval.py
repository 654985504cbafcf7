#!/usr/bin/env python3
"""The numpy pipeline users run today (what FaceFormer/Imitator/CodeTalker-style evaluation scripts
do): np.load every file, G[::2], truncate, vectorised numpy metrics, and Lip-Sync with the pure-Python DTW
as 3DiFACE vendors it (pierre-rouanet/dtw: `dtw(gt.reshape(-1, 1), pred.reshape(-1, 1),
dist=lambda x, y: norm(x - y, ord=1))`, divided by the ground-truth length).

    /usr/bin/python3 bench/peer_eval.py DATA_DIR PRED_DIR OUT.json
"""
import glob
import json
import os
import pickle
import sys

import numpy as np
from numpy.linalg import norm


def dtw(x, y, dist):
    """The vendored pierre-rouanet `dtw` as 3DiFACE calls it: x, y of shape (T, 1), a Python
    `dist` per cell, the accumulation loop, and the traceback of the warping path."""
    r, c = len(x), len(y)
    D0 = np.zeros((r + 1, c + 1))
    D0[0, 1:] = np.inf
    D0[1:, 0] = np.inf
    D1 = D0[1:, 1:]
    for i in range(r):
        for j in range(c):
            D1[i, j] = dist(x[i], y[j])
    C = D1.copy()
    for i in range(r):
        for j in range(c):
            D1[i, j] += min(D0[i, j], D0[i, j + 1], D0[i + 1, j])
    i, j = np.array(D0.shape) - 2
    p, q = [i], [j]
    while i > 0 or j > 0:
        tb = np.argmin((D0[i, j], D0[i, j + 1], D0[i + 1, j]))
        if tb == 0:
            i, j = i - 1, j - 1
        elif tb == 1:
            i -= 1
        else:
            j -= 1
        p.insert(0, i)
        q.insert(0, j)
    return D1[-1, -1], C, D1, (np.array(p), np.array(q))


def main():
    data, pred, out = sys.argv[1:4]
    reg = json.load(open(os.path.join(data, "regions.json")))
    lips = np.unique(np.array(reg["regions"]["lips"]))
    upper = np.unique(np.array(reg["regions"]["forehead"] + reg["regions"]["eye_region"]))
    up, lo = reg["lip_pair"]["upper"], reg["lip_pair"]["lower"]
    templates = pickle.load(open(os.path.join(data, "templates.pkl"), "rb"), encoding="latin1")
    acc = {k: [] for k in ["lip_sync", "lip_max", "l2_lip", "l2_lip_imitator", "l2_face", "lve_meshtalk",
                           "fdd_codetalker", "fdd_abs", "mve", "velocity_error"]}
    lve_frames = []
    for f in sorted(glob.glob(os.path.join(pred, "*.npy"))):
        sid = os.path.basename(f)[:-4]
        P = np.load(f).reshape(-1, templates[sid.rsplit("_", 1)[0]].shape[0], 3).astype(np.float64)
        G = np.load(os.path.join(data, "vertices_npy", sid + ".npy")).reshape(-1, P.shape[1], 3)[::2].astype(np.float64)
        T = min(len(P), len(G))
        P, G = P[:T], G[:T]
        tpl = templates[sid.rsplit("_", 1)[0]].astype(np.float64)
        d = np.linalg.norm(P - G, axis=2)
        acc["l2_face"].append((d * 1000).mean())
        acc["lip_max"].append((d[:, lips] * 1000).max(axis=1).mean())
        acc["l2_lip"].append((d[:, lips] * 1000).mean())
        acc["l2_lip_imitator"].append((d[:, lips] * 1000).sum() / (T * P.shape[1]))
        acc["mve"].append(d.mean())
        lve_frames.extend((d[:, lips] ** 2).max(axis=1).tolist())
        Pc = P[:, lips] - P[:, lips].mean(axis=1, keepdims=True)
        Gc = G[:, lips] - G[:, lips].mean(axis=1, keepdims=True)
        acc["lve_meshtalk"].append(np.linalg.norm(Pc - Gc, axis=2).max(axis=1).mean())
        mG = ((G[:, upper] - tpl[upper]) ** 2).sum(axis=2).std(axis=0).mean()
        mP = ((P[:, upper] - tpl[upper]) ** 2).sum(axis=2).std(axis=0).mean()
        acc["fdd_codetalker"].append(mG - mP)
        acc["fdd_abs"].append(abs(mG - mP))
        acc["velocity_error"].append((np.linalg.norm(np.diff(P, axis=0) - np.diff(G, axis=0), axis=2) * 1000).mean())
        dG = np.linalg.norm(G[:, up] - G[:, lo], axis=1) * 1000
        dP = np.linalg.norm(P[:, up] - P[:, lo], axis=1) * 1000
        d_, _, acc_cost, _ = dtw(dG.reshape(-1, 1), dP.reshape(-1, 1), dist=lambda x, y: norm(x - y, ord=1))
        acc["lip_sync"].append(d_ / acc_cost.shape[0])
    res = {k: float(np.mean(v)) for k, v in acc.items()}
    res["lve_codetalker"] = float(np.mean(lve_frames))
    json.dump(res, open(out, "w"), indent=1)


if __name__ == "__main__":
    main()
