"""3D MEAD FLAME parameters -> vertices with numpy, as ProbTalk3D's pre_process/param_to_vert.py
does it through FLAME_PyTorch (uuembodiedsocialai/ProbTalk3D @ c7d157a; docs/FORMATS.md "3D MEAD"):
shape = columns 0:300, expression = 300:400, jaw = 400:403; the global rotation (the script's
"neck pose" zeros), the neck and eye poses and the translation are zero.

An independent numpy port of FLAME's linear blend skinning (smplx lbs.py) in float64, used by the
tests as the reference for lipbench's conversion and by the demo to write predictions:

  /usr/bin/python3 tools/mead_to_vertices.py --data DIR --flame-model generic_model.npz --out PRED \
      [--ids a,b,...] [--expression-scale 1.0] [--jaw-scale 1.0]

writes PRED/<id>.npy (T, V, 3) float32 for each param/<id>.npy (or the ids given). The scales
multiply the expression and jaw parameters first (the demo's under-articulating "method").
Reads the model from a .npz with FLAME's keys (J_regressor dense), as `lipbench synth --preset
mead-mini` writes it.
"""
import argparse
import os

import numpy as np


def load_model(path):
    z = np.load(path)
    return {k: np.asarray(z[k], dtype=np.float64) if k != "f" and k != "kintree_table" else z[k] for k in z.files}


def rodrigues(r):
    """(N, 3) axis-angle -> (N, 3, 3), with smplx's epsilon (angle = |r + 1e-8|)."""
    angle = np.linalg.norm(r + 1e-8, axis=1, keepdims=True)
    axis = r / angle
    c, s = np.cos(angle)[:, :, None], np.sin(angle)[:, :, None]
    x, y, z = axis[:, 0], axis[:, 1], axis[:, 2]
    zero = np.zeros_like(x)
    K = np.stack([zero, -z, y, z, zero, -x, -y, x, zero], axis=1).reshape(-1, 3, 3)
    return np.eye(3)[None] + s * K + (1 - c) * (K @ K)


def flame_vertices(m, shape, expression, pose):
    """shape (T, 300), expression (T, 100), pose (T, 15) = global, neck, jaw, eyes -> (T, V, 3)."""
    T = shape.shape[0]
    V = m["v_template"].shape[0]
    parents = np.array(m["kintree_table"][0], dtype=np.int64)
    parents[0] = -1
    betas = np.concatenate([shape, expression], axis=1)
    out = np.zeros((T, V, 3))
    for t in range(T):
        v_shaped = m["v_template"] + np.einsum("vck,k->vc", m["shapedirs"][:, :, :betas.shape[1]], betas[t])
        J = m["J_regressor"] @ v_shaped
        R = rodrigues(pose[t].reshape(-1, 3))
        feat = (R[1:] - np.eye(3)[None]).reshape(-1)
        v_posed = v_shaped + np.einsum("vcp,p->vc", m["posedirs"], feat)
        nj = J.shape[0]
        G = np.zeros((nj, 4, 4))
        for j in range(nj):
            L = np.eye(4)
            L[:3, :3] = R[j]
            L[:3, 3] = J[j] - (J[parents[j]] if parents[j] >= 0 else 0)
            G[j] = L if parents[j] < 0 else G[parents[j]] @ L
        A = G.copy()
        for j in range(nj):
            A[j, :3, 3] -= G[j, :3, :3] @ J[j]
        W = m["weights"]
        Tv = np.einsum("vj,jab->vab", W, A)
        hom = np.concatenate([v_posed, np.ones((V, 1))], axis=1)
        out[t] = np.einsum("vab,vb->va", Tv, hom)[:, :3]
    return out


def mead_vertices(m, params, expression_scale=1.0, jaw_scale=1.0):
    p = np.asarray(params, dtype=np.float64).reshape(-1, 403)
    pose = np.zeros((p.shape[0], 15))
    pose[:, 6:9] = p[:, 400:403] * jaw_scale
    return flame_vertices(m, p[:, :300], p[:, 300:400] * expression_scale, pose)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", required=True)
    ap.add_argument("--flame-model", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--ids", default="")
    ap.add_argument("--expression-scale", type=float, default=1.0)
    ap.add_argument("--jaw-scale", type=float, default=1.0)
    a = ap.parse_args()
    m = load_model(a.flame_model)
    os.makedirs(a.out, exist_ok=True)
    ids = a.ids.split(",") if a.ids else sorted(f[:-4] for f in os.listdir(os.path.join(a.data, "param")) if f.endswith(".npy"))
    for i in ids:
        v = mead_vertices(m, np.load(os.path.join(a.data, "param", i + ".npy")), a.expression_scale, a.jaw_scale)
        np.save(os.path.join(a.out, i + ".npy"), v.astype(np.float32))


if __name__ == "__main__":
    main()
