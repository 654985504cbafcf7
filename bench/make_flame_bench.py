"""A 3D MEAD-sized set for bench/flame_bench.sh: S sequences of T frames at 25 fps, each as FLAME
parameters in the 3dmead layout ((1, T, 403): a constant shape per sequence, as 3D MEAD's
reconstructions and ProbTalk3D's templates have it, expression and jaw moving) and as the vertex
file (T, 5023 * 3) float32 that stands for it (template + blend shapes; the vertices' values do not
matter for the timing, their size does). The FLAME model is the synthetic one of
tools/fixtures/flame_fixtures.py (the real layout).

usage: make_flame_bench.py OUT [SEQUENCES] [FRAMES]
  OUT/generic_model.pkl, OUT/data/{template.obj, S01_<k>.npy}, OUT/params/S01_<k>.npy
"""
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tools", "fixtures"))
import flame_fixtures  # noqa: E402


def main():
    out = sys.argv[1]
    S = int(sys.argv[2]) if len(sys.argv) > 2 else 400
    T = int(sys.argv[3]) if len(sys.argv) > 3 else 100
    flame_fixtures.write(out)  # out/flame/generic_model.pkl
    a = flame_fixtures.model_arrays()
    tmpl = a["v_template"].astype(np.float32)
    dirs = a["shapedirs"].reshape(-1, 400).astype(np.float32)  # (V*3, 400)
    os.makedirs(os.path.join(out, "data"), exist_ok=True)
    os.makedirs(os.path.join(out, "params"), exist_ok=True)
    with open(os.path.join(out, "data", "template.obj"), "w") as fh:
        for v in tmpl:
            fh.write("v %.7g %.7g %.7g\n" % tuple(v))
    rng = np.random.RandomState(403)
    for k in range(S):
        p = np.zeros((T, 403), dtype=np.float32)
        p[:, :300] = rng.normal(0, 0.5, 300)                     # one shape per sequence
        p[:, 300:400] = rng.normal(0, 0.8, (T, 100))
        p[:, 400] = np.abs(rng.normal(0, 0.1, T))                # jaw opening
        name = "S01_%04d.npy" % k
        np.save(os.path.join(out, "params", name), p[None])
        v = tmpl.reshape(1, -1) + p[:, :400] @ dirs.T
        np.save(os.path.join(out, "data", name), v.astype(np.float32))
    print("wrote %d sequences of %d frames to %s" % (S, T, out))


if __name__ == "__main__":
    main()
