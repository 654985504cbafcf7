"""smplx's FLAME layer as written, timed on CPU, beside lipbench's (bench/flame_bench.sh; bench/RESULTS.md).

usage: flame_torch_speed.py SMPLX_CHECKOUT MODEL_DIR [THREADS]
  SMPLX_CHECKOUT: a checkout of vchoutas/smplx (1265df7 was measured)
  MODEL_DIR: a folder with FLAME_NEUTRAL.pkl (e.g. a link to bench/flame_bench.sh's synthetic
  generic_model.pkl) and flame_static_embedding.pkl (written here when missing)
Converts 4000 frames in batches of 100 (num_betas 300, 100 expressions, a constant shape and a
moving jaw, as make_flame_bench.py's set): conversion only, no file reading or scoring.
"""
import os
import pickle
import sys
import time

import numpy as np

sys.path[:0] = [sys.argv[1], os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools", "fixtures", "chumpy_stub")]
import torch  # noqa: E402
import smplx  # noqa: E402

model_dir = sys.argv[2]
torch.set_num_threads(int(sys.argv[3]) if len(sys.argv) > 3 else 1)
emb = os.path.join(model_dir, "flame_static_embedding.pkl")
if not os.path.exists(emb):
    rng = np.random.RandomState(3)
    with open(emb, "wb") as fh:
        pickle.dump({"lmk_face_idx": rng.randint(0, 9976, 51).astype(np.int64),
                     "lmk_b_coords": rng.dirichlet([1, 1, 1], 51)}, fh, protocol=2)
B = 100
m = smplx.FLAME(model_path=model_dir, batch_size=B, num_expression_coeffs=100, num_betas=300, use_face_contour=False)
rng = np.random.RandomState(0)
with torch.no_grad():
    shape = torch.tensor(rng.normal(0, 0.5, (B, 300)), dtype=torch.float32)
    t0, n = time.time(), 0
    while n < 4000:
        exp = torch.tensor(rng.normal(0, 0.8, (B, 100)), dtype=torch.float32)
        jaw = torch.zeros(B, 3)
        jaw[:, 0] = torch.tensor(np.abs(rng.normal(0, 0.1, B)), dtype=torch.float32)
        m(betas=shape, expression=exp, jaw_pose=jaw)
        n += B
    dt = time.time() - t0
print("smplx FLAME, torch %s, %d threads: %.0f frames/s (%d frames in %.2f s)" % (torch.__version__, torch.get_num_threads(),
                                                                               n / dt, n, dt))
