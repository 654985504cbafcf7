"""smplx's FLAME layer as written, timed on CPU, beside lipbench's (bench/flame_bench.sh; bench/RESULTS.md).

usage: flame_torch_speed.py SMPLX_GIT_DIR MODEL_DIR [THREADS]
  SMPLX_GIT_DIR: a git clone or mirror of vchoutas/smplx (1265df7 was measured; its HEAD is extracted)
  MODEL_DIR: a folder with FLAME_NEUTRAL.pkl (a link to bench/flame_bench.sh's synthetic
  generic_model.pkl) and flame_static_embedding.pkl (written here when missing)
Converts 4000 frames in batches of 100 (num_betas 300, 100 expressions, a constant shape and a
moving jaw, as make_flame_bench.py's set): conversion only, no file reading or scoring.
"""
import os, sys, time, subprocess, tempfile, pickle  # noqa: E401
HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tools", "fixtures")
work = tempfile.mkdtemp()
d = os.path.join(work, "smplx")
os.makedirs(d)
subprocess.run("git --git-dir=%s archive HEAD | tar -x -C %s" % (sys.argv[1], d), shell=True, check=True)
sys.path[:0] = [os.path.join(HERE, "chumpy_stub"), d]
import torch, numpy as np  # noqa: E401,E402
torch.set_num_threads(int(sys.argv[3]) if len(sys.argv) > 3 else 1)
import smplx  # noqa: E402
model = sys.argv[2]
emb = os.path.join(model, "flame_static_embedding.pkl")
if not os.path.exists(emb):
    r = np.random.RandomState(3)
    with open(emb, "wb") as fh:
        pickle.dump({"lmk_face_idx": r.randint(0, 9976, 51).astype(np.int64), "lmk_b_coords": r.dirichlet([1, 1, 1], 51)},
                    fh, protocol=2)
B = 100
m = smplx.FLAME(model_path=model, batch_size=B, num_expression_coeffs=100, num_betas=300, use_face_contour=False)
rng = np.random.RandomState(0)
with torch.no_grad():
    shape = torch.tensor(rng.normal(0, 0.5, (B, 300)), dtype=torch.float32)
    t0 = time.time()
    n = 0
    while n < 4000:
        exp = torch.tensor(rng.normal(0, 0.8, (B, 100)), dtype=torch.float32)
        jaw = torch.zeros(B, 3)
        jaw[:, 0] = torch.tensor(np.abs(rng.normal(0, 0.1, B)), dtype=torch.float32)
        out = m(betas=shape, expression=exp, jaw_pose=jaw)
        n += B
    dt = time.time() - t0
print("smplx FLAME, torch %s, %d threads: %.0f frames/s (%d frames in %.2f s)"
      % (torch.__version__, torch.get_num_threads(), n / dt, n, dt))
