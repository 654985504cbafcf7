#!/usr/bin/env python3
"""Independent numpy implementation of lipbench's metric dialects (docs/METRICS.md), used to
cross-check the C++ library (tests/metrics/numpy_crosscheck_test.cpp).

Written from the definitions in METRICS.md, not from the C++ code: vectorised numpy for the
vertex metrics, a pure-Python DTW loop in the style of the pierre-rouanet `dtw` package that
3DiFACE/Imitator vendor, and the aggregation each paper uses.

    /usr/bin/python3 tools/metrics_reference.py --generate DIR --seed 1

writes a small random dataset to DIR:
    template.bin           V×3 float32 (meters)
    pred_<i>.bin           T_p×V×3 float32, 30 fps
    gt_<i>.bin             T_g×V×3 float32, 60 fps (T_g ≈ 2·T_p ± a few frames)
    meta.json              shapes, fps, raw region lists (unsorted, with duplicates), lip pair,
                           mesh faces and a 51-landmark barycentric embedding
    expected.json          every metric per sequence and aggregated, the per-vertex error, the
                           lip distance curves and the DTW path of sequence 0
The .bin files are raw little-endian float32 in C order (numpy's ndarray.tofile).
"""
import argparse
import json
import math
import os

import numpy as np

METRICS = ["lip_sync", "lip_max", "l2_lip", "l2_lip_imitator", "l2_face", "lve_codetalker",
           "lve_meshtalk", "fdd_codetalker", "fdd_abs", "mve", "mve_pooled", "velocity_error"]


# ---------------------------------------------------------------- alignment
def align(pred, pred_fps, gt, gt_fps):
    """G[::k] when gt_fps/pred_fps is an integer k (P[::k] for the converse), then both cut to
    the shorter length. Returns (P, G, frames_dropped)."""
    r = gt_fps / pred_fps
    if abs(r - round(r)) <= 1e-9 and round(r) >= 1:
        gt = gt[::int(round(r))]
    else:
        r = pred_fps / gt_fps
        if abs(r - round(r)) > 1e-9 or round(r) < 1:
            raise ValueError("frame rates are not in an integer ratio")
        pred = pred[::int(round(r))]
    n = min(len(pred), len(gt))
    return pred[:n], gt[:n], abs(len(pred) - len(gt))


# ---------------------------------------------------------------- DTW (pierre-rouanet style)
def dtw(x, y):
    """Unwindowed DTW, dist |x_i - y_j|, returns (D1[-1, -1], path) with the package's
    traceback (argmin over diagonal, up, left; first wins on ties)."""
    r, c = len(x), len(y)
    D0 = np.zeros((r + 1, c + 1))
    D0[0, 1:] = np.inf
    D0[1:, 0] = np.inf
    D1 = D0[1:, 1:]
    for i in range(r):
        for j in range(c):
            D1[i, j] = abs(x[i] - y[j])
    for i in range(r):
        for j in range(c):
            D1[i, j] += min(D0[i, j], D0[i, j + 1], D0[i + 1, j])
    if r == 1:
        path = (np.zeros(c, dtype=int), np.arange(c))
    elif c == 1:
        path = (np.arange(r), np.zeros(r, dtype=int))
    else:
        i, j = np.array(D0.shape) - 2
        p, q = [i], [j]
        while i > 0 or j > 0:
            tb = np.argmin((D0[i, j], D0[i, j + 1], D0[i + 1, j]))
            if tb == 0:
                i -= 1
                j -= 1
            elif tb == 1:
                i -= 1
            else:
                j -= 1
            p.insert(0, i)
            q.insert(0, j)
        path = (np.array(p), np.array(q))
    return D1[-1, -1], path


# ---------------------------------------------------------------- lip distance
def lip_distance_pair(X, upper, lower):
    return np.linalg.norm(X[:, upper] - X[:, lower], axis=1) * 1000.0


def landmarks(X, faces, lmk_face_idx, lmk_b_coords):
    """(T, L, 3): sum_k b_k * x[face[k]] (as smplx.lbs.vertices2landmarks)."""
    tri = X[:, faces[lmk_face_idx]]  # T, L, 3 (corners), 3 (xyz)
    return np.einsum("tlkc,lk->tlc", tri, lmk_b_coords)


def lip_distance_landmarks(X, faces, lmk_face_idx, lmk_b_coords, upper=45, lower=49):
    lm = landmarks(X, faces, lmk_face_idx, lmk_b_coords)
    return np.linalg.norm(lm[:, upper] - lm[:, lower], axis=1) * 1000.0


# ---------------------------------------------------------------- ports of the authors' code
def codetalker_fdd(vertices_pred, vertices_gt, template, upper_map):
    """gt_motion_std - pred_motion_std as CodeTalker's main/cal_metric.py computes it (repository
    Doubiiu/CodeTalker, commit e687bbe64bb3553d5653041a9d80a62eae593ebf), step for step: motion =
    vertices - template (numpy promotes float32 vertices and a float64 template to float64),
    squared per coordinate, stacked vertex-major then transposed to (T, |U|, 3), summed over xyz,
    population std over frames, mean over the upper-face vertices. vertices_*: (T, V, 3) as the
    files give them; template: (V, 3) as the pickle gives it; upper_map: list of indices."""
    V = template.reshape(-1, 3).shape[0]
    motion_pred = vertices_pred - template.reshape(1, V, 3)
    motion_gt = vertices_gt - template.reshape(1, V, 3)
    L2_dis_upper = np.array([np.square(motion_gt[:, v, :]) for v in upper_map])
    L2_dis_upper = np.transpose(L2_dis_upper, (1, 0, 2))
    L2_dis_upper = np.sum(L2_dis_upper, axis=2)
    L2_dis_upper = np.std(L2_dis_upper, axis=0)
    gt_motion_std = np.mean(L2_dis_upper)
    L2_dis_upper = np.array([np.square(motion_pred[:, v, :]) for v in upper_map])
    L2_dis_upper = np.transpose(L2_dis_upper, (1, 0, 2))
    L2_dis_upper = np.sum(L2_dis_upper, axis=2)
    L2_dis_upper = np.std(L2_dis_upper, axis=0)
    pred_motion_std = np.mean(L2_dis_upper)
    return float(gt_motion_std - pred_motion_std)


def facediffuser_mve(pairs):
    """FaceDiffuser's printed "Mean Vertex Error" (evaluation/compute_objective_metrics.py,
    repository uuembodiedsocialai/FaceDiffuser, commit 8d480dfc40df9af93b96cace5336b506f7b787bb):
    the frames of every sequence are stacked, then one mean over all frames and vertices of
    ‖G − P‖. pairs: [(P, G)] of (T_i, V, 3) arrays, already cut to a common length."""
    vertices_gt_all, vertices_pred_all = [], []
    for vertices_pred, vertices_gt in pairs:
        vertices_gt_all.extend(list(vertices_gt))
        vertices_pred_all.extend(list(vertices_pred))
    vertices_gt_all = np.array(vertices_gt_all)
    vertices_pred_all = np.array(vertices_pred_all)
    distances = np.linalg.norm(vertices_gt_all - vertices_pred_all, axis=2)
    return float(np.mean(distances))


# ---------------------------------------------------------------- per-sequence metrics
def sequence_metrics(P, G, L, U, template, lip_pair):
    """P, G: aligned (T, V, 3) float64 meters. L, U: de-duplicated index arrays."""
    T, V, _ = P.shape
    e = np.linalg.norm(P - G, axis=2)  # (T, V) meters
    m = {}
    # Imitator dialect (mm)
    m["l2_face"] = e.mean() * 1000.0
    m["lip_max"] = e[:, L].max(axis=1).mean() * 1000.0
    m["l2_lip"] = e[:, L].mean() * 1000.0
    mask = np.zeros(V)
    mask[L] = 1.0
    m["l2_lip_imitator"] = (e * 1000.0 * mask[None, :]).sum() / (T * V)
    dG = lip_distance_pair(G, *lip_pair)
    dP = lip_distance_pair(P, *lip_pair)
    cost, _ = dtw(dG, dP)
    m["lip_sync"] = cost / len(dG)
    # CodeTalker: squared, per-frame max over lips; pooled later
    lve_frames = (((P[:, L] - G[:, L]) ** 2).sum(axis=2)).max(axis=1)
    m["lve_codetalker"] = lve_frames.mean()
    # MeshTalk: centred lips
    Pc = P[:, L] - P[:, L].mean(axis=1, keepdims=True)
    Gc = G[:, L] - G[:, L].mean(axis=1, keepdims=True)
    m["lve_meshtalk"] = np.linalg.norm(Pc - Gc, axis=2).max(axis=1).mean()
    # FDD: std over t (ddof 0) of squared distance to the template
    mG = ((G[:, U] - template[U]) ** 2).sum(axis=2)
    mP = ((P[:, U] - template[U]) ** 2).sum(axis=2)
    fdd = np.std(mG, axis=0).mean() - np.std(mP, axis=0).mean()
    m["fdd_codetalker"] = fdd
    m["fdd_abs"] = abs(fdd)
    m["mve"] = e.mean()
    m["mve_pooled"] = facediffuser_mve([(P, G)])  # one sequence: its own frames pooled
    vel = np.linalg.norm(np.diff(P, axis=0) - np.diff(G, axis=0), axis=2)
    m["velocity_error"] = vel.mean() * 1000.0
    return {k: float(v) for k, v in m.items()}, lve_frames, e.mean(axis=0) * 1000.0, dG, dP


def aggregate(per_seq, lve_frames_all, aligned_pairs):
    """aligned_pairs: [(P, G)] per sequence, as scored (FaceDiffuser's MVE pools their frames)."""
    out = {k: float(np.mean([s[k] for s in per_seq])) for k in METRICS}
    out["lve_codetalker"] = float(np.concatenate(lve_frames_all).mean())  # pooled frames
    out["mve_pooled"] = facediffuser_mve(aligned_pairs)
    return out


# ---------------------------------------------------------------- random dataset
def generate(outdir, seed):
    rng = np.random.default_rng(seed)
    V, pred_fps, gt_fps = 60, 30.0, 60.0
    template = rng.normal(0.0, 0.05, size=(V, 3)).astype(np.float32)
    perm = rng.permutation(V)
    lips_unique = perm[:14]
    lips_raw = np.concatenate([lips_unique, lips_unique[[3, 7]]])
    rng.shuffle(lips_raw)
    forehead = perm[20:32]
    eye_region = np.concatenate([perm[29:44], perm[20:21]])  # overlaps forehead in 4 vertices
    lip_pair = [int(lips_unique[0]), int(lips_unique[1])]
    F = 80
    faces = np.array([rng.choice(V, 3, replace=False) for _ in range(F)], dtype=np.int32)
    lmk_face_idx = rng.integers(0, F, size=51).astype(np.int64)
    b = rng.uniform(0.05, 1.0, size=(51, 3))
    lmk_b_coords = b / b.sum(axis=1, keepdims=True)

    def motion(t_seconds, amp, phase, freq):
        # (T, V, 3) smooth displacement, meters
        return amp * np.sin(2 * np.pi * freq[None] * t_seconds[:, None, None] + phase[None])

    offsets = [-3, 5, 0, 1]  # strided gt shorter by 1, longer by 3, equal, longer by 1
    scales = [0.3, 1.6, 0.8, 0.4]  # predicted motion amplitude: FDD of both signs
    seqs, per_seq, lve_all, curves, pairs = [], [], [], [], []
    L = np.unique(lips_raw)
    U = np.unique(np.concatenate([forehead, eye_region]))
    os.makedirs(outdir, exist_ok=True)
    template.astype("<f4").tofile(os.path.join(outdir, "template.bin"))
    for i, off in enumerate(offsets):
        Tp = int(rng.integers(18, 30))
        Tg = 2 * Tp + off
        phase = rng.uniform(0, 2 * np.pi, size=(V, 3))
        freq = rng.uniform(0.5, 4.0, size=(V, 3))
        amp = np.full((V, 3), 0.002)
        amp[L] = 0.006  # lips move more
        tg = np.arange(Tg) / gt_fps
        tp = np.arange(Tp) / pred_fps
        gt = template[None] + motion(tg, amp, phase, freq)
        pred = (template[None] + motion(tp, scales[i] * amp, phase + 0.3, freq)
                + rng.normal(0.0, 0.0005, size=(Tp, V, 3)) + np.array([0.001, -0.0005, 0.0002]))
        gt = gt.astype(np.float32)
        pred = pred.astype(np.float32)
        gt.astype("<f4").tofile(os.path.join(outdir, "gt_%d.bin" % i))
        pred.astype("<f4").tofile(os.path.join(outdir, "pred_%d.bin" % i))
        P, G, dropped = align(pred.astype(np.float64), pred_fps, gt.astype(np.float64), gt_fps)
        m, lve_frames, pve, dG, dP = sequence_metrics(P, G, L, U, template.astype(np.float64), lip_pair)
        dGl = lip_distance_landmarks(G, faces, lmk_face_idx, lmk_b_coords)
        dPl = lip_distance_landmarks(P, faces, lmk_face_idx, lmk_b_coords)
        m_lmk = float(dtw(dGl, dPl)[0] / len(dGl))
        seq_id = "Subject%d_sentence%02d" % (i % 2, i)
        seqs.append({"id": seq_id, "pred_file": "pred_%d.bin" % i, "gt_file": "gt_%d.bin" % i,
                     "pred_frames": Tp, "gt_frames": Tg})
        per_seq.append(m)
        lve_all.append(lve_frames)
        pairs.append((P, G))
        entry = {"id": seq_id, "frames": int(len(P)), "frames_dropped": int(dropped), "metrics": m,
                 "lip_sync_landmarks": m_lmk, "per_vertex_error_mm": pve.tolist(),
                 "lip_distance_gt": dG.tolist(), "lip_distance_pred": dP.tolist(),
                 "lve_sum": float(lve_frames.sum())}
        if i == 0:
            _, path = dtw(dG, dP)
            entry["dtw_path"] = [[int(a), int(c)] for a, c in zip(*path)]
        curves.append(entry)

    meta = {"vertices": V, "pred_fps": pred_fps, "gt_fps": gt_fps, "sequences": seqs,
            "lips_raw": [int(v) for v in lips_raw],
            "upper_face_raw": {"forehead": [int(v) for v in forehead],
                               "eye_region": [int(v) for v in eye_region]},
            "lip_pair": lip_pair, "faces": faces.tolist(),
            "lmk_face_idx": lmk_face_idx.tolist(), "lmk_b_coords": lmk_b_coords.tolist()}
    agg = aggregate(per_seq, lve_all, pairs)
    expected = {"metrics": METRICS, "sequences": curves, "aggregate": agg,
                "lip_sync_landmarks_mean": float(np.mean([c["lip_sync_landmarks"] for c in curves])),
                "lips_unique": L.tolist(), "upper_face_unique": U.tolist()}
    with open(os.path.join(outdir, "meta.json"), "w") as f:
        json.dump(meta, f, indent=1)
    with open(os.path.join(outdir, "expected.json"), "w") as f:
        json.dump(expected, f, indent=1)
    assert all(math.isfinite(v) for v in agg.values())


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--generate", metavar="DIR", required=True, help="write a random dataset and its expected metrics")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    generate(args.generate, args.seed)


if __name__ == "__main__":
    main()
