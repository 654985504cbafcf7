#pragma once
// The data of the tests of predictions at a rate that is not an integer ratio of the ground
// truth's (tests/cli/eval_rates_test.cpp, tests/pipeline/eval_rates_test.cpp): a BIWI-layout
// folder (V = 30) and the expected values, written by numpy.
#include <string>

#include "test_files.hpp"
#include "test_util.hpp"

namespace lipbench::test {

/// BIWI layout (25 fps): F2_e37 (50 frames) and M3_e37 (47 frames); predictions of the same motion
/// sampled at 30 fps (60 and 57 frames) plus noise in pred30/, and the expected lve_codetalker
/// (pooled) and mve (mean over sequences) after np.interp to 25 fps in expected.json.
struct RateData {
  ScratchDir dir{"eval-rates"};
  std::string data = dir / "BIWI", pred = dir / "pred30";
  RateData() {
    run_python_check(dir, R"PY(
import json, os, pickle, sys
import numpy as np
d = sys.argv[1]
V = 30
rng = np.random.RandomState(11)
root = os.path.join(d, "BIWI")
for s in ("vertices_npy", "regions"):
    os.makedirs(os.path.join(root, s))
os.makedirs(os.path.join(d, "pred30"))
lips = [3, 4, 5, 9, 12]
upper = [0, 1, 2, 20, 21]
open(os.path.join(root, "regions", "lve.txt"), "w").write(", ".join(map(str, lips)))
open(os.path.join(root, "regions", "fdd.txt"), "w").write(", ".join(map(str, upper)))
templates = {}
def motion(t, phase):  # a smooth motion, meters; t in seconds, shape (len(t), V, 3)
    k = np.arange(V * 3).reshape(1, V, 3)
    return 0.004 * np.sin(2 * np.pi * (1.3 + 0.05 * k) * t.reshape(-1, 1, 1) + phase + 0.1 * k)
gt_all, pr_all, mve = [], [], []
for subj, Tg, Tp in (("F2", 50, 60), ("M3", 47, 57)):
    tpl = rng.standard_normal((V, 3)) * 0.1
    templates[subj] = tpl
    phase = 0.3 if subj == "F2" else 1.1
    g = (tpl + motion(np.arange(Tg) / 25.0, phase)).astype(np.float32)
    p = (tpl + motion(np.arange(Tp) / 30.0, phase) + rng.standard_normal((Tp, V, 3)) * 5e-4).astype(np.float32)
    np.save(os.path.join(root, "vertices_npy", subj + "_e37.npy"), g.reshape(Tg, V * 3))
    np.save(os.path.join(d, "pred30", subj + "_e37.npy"), p.reshape(Tp, V * 3))
    # numpy.interp per coordinate: prediction frame i at i/30 s, output frame j at j/25 s, every
    # output time within the prediction's span [0, (Tp-1)/30]
    L = int(np.floor((Tp - 1) * 25 / 30)) + 1
    xp, x = np.arange(Tp) / 30.0, np.arange(L) / 25.0
    flat = p.reshape(Tp, -1).astype(np.float64)
    r = np.stack([np.interp(x, xp, flat[:, c]) for c in range(flat.shape[1])], axis=1).astype(np.float32)
    r = r.reshape(L, V, 3).astype(np.float64)
    T = min(L, Tg)
    gg, rr = g[:T].astype(np.float64), r[:T]
    gt_all.append(gg); pr_all.append(rr)
    mve.append(float(np.mean(np.linalg.norm(rr - gg, axis=2))))
G, P = np.concatenate(gt_all), np.concatenate(pr_all)
lve = float(np.mean(np.max(np.sum((G[:, lips] - P[:, lips]) ** 2, axis=2), axis=1)))
with open(os.path.join(root, "templates.pkl"), "wb") as f:
    pickle.dump(templates, f)
json.dump({"lve_codetalker": lve, "mve": float(np.mean(mve)), "frames": {"F2_e37": 50, "M3_e37": 47}},
          open(os.path.join(d, "expected.json"), "w"))
)PY", dir.path.string());
  }
};

}  // namespace lipbench::test
