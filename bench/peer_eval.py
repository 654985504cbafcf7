#!/usr/bin/env python3
"""The numpy pipeline users run today (what FaceFormer/Imitator/CodeTalker-style evaluation scripts
do): np.load every file, G[::2], truncate, vectorised numpy metrics, the pure-Python DTW loop as
vendored by 3DiFACE (pierre-rouanet/dtw style: full cost matrix, Python double loop).

    /usr/bin/python3 bench/peer_eval.py DATA_DIR PRED_DIR OUT.json
"""
import glob
import json
import os
import pickle
import sys

import numpy as np


def dtw(x, y):
    n, m = len(x), len(y)
    D = np.full((n + 1, m + 1), np.inf)
    D[0, 0] = 0
    for i in range(1, n + 1):
        for j in range(1, m + 1):
            c = abs(x[i - 1] - y[j - 1])
            D[i, j] = c + min(D[i - 1, j - 1], D[i - 1, j], D[i, j - 1])
    return D[n, m]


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
        acc["lip_sync"].append(dtw(dG, dP) / len(dG))
    res = {k: float(np.mean(v)) for k, v in acc.items()}
    res["lve_codetalker"] = float(np.mean(lve_frames))
    json.dump(res, open(out, "w"), indent=1)


if __name__ == "__main__":
    main()
