"""lipbench.score(landmarks=...): the lip distance between barycentric landmarks (FLAME's static
embedding, Imitator's 45/49), against numpy (docs/METRICS.md: l_t = Σ_k b_k x_t[face_k],
d_t = ‖l_t,upper − l_t,lower‖·1000, Lip-Sync = DTW(d_gt, d_pred) / T) and `lipbench eval
--landmarks` on the same files."""
import json
import pickle

import numpy as np
import pytest

import lipbench
from conftest import run_cli, ref_dtw_per_frame, ref_lip_max

ID = "SynthTalk_000004_TA_sentence21"


@pytest.fixture(scope="module")
def emb(tiny, tmp_path_factory):
    """A 51-landmark embedding on a mesh of the tiny data's V (faces and barycentric weights drawn
    here), as a pickle and an OBJ file for the CLI."""
    d = tmp_path_factory.mktemp("lmk")
    rng = np.random.default_rng(45)
    V = tiny.V
    faces = np.stack([rng.permutation(V)[:3] for _ in range(300)]).astype(np.int64)
    face_idx = rng.integers(0, len(faces), 51).astype(np.int64)
    bary = rng.dirichlet(np.ones(3), 51)
    with open(d / "emb.pkl", "wb") as f:
        pickle.dump({"lmk_face_idx": face_idx, "lmk_b_coords": bary}, f, protocol=2)
    tmpl = next(iter(tiny.templates.values())).reshape(V, 3)
    with open(d / "mesh.obj", "w") as f:
        for v in tmpl:
            f.write("v %.9g %.9g %.9g\n" % tuple(v))
        for a, b, c in faces + 1:
            f.write(f"f {a} {b} {c}\n")
    return {"dir": d, "faces": faces, "face_idx": face_idx, "bary": bary, "pkl": d / "emb.pkl", "obj": d / "mesh.obj"}


def ref_landmark_lip_sync(P, G, e, upper=45, lower=49):
    def dist(X):
        X = X.astype(np.float64)
        pts = []
        for i in (upper, lower):
            tri = e["faces"][e["face_idx"][i]]
            pts.append(np.einsum("k,tkc->tc", e["bary"][i], X[:, tri]))
        return np.linalg.norm(pts[0] - pts[1], axis=-1) * 1000
    return ref_dtw_per_frame(dist(G), dist(P))


def aligned(tiny):
    g, p = tiny.gt[ID][::2], tiny.pred[ID]
    T = min(len(g), len(p))
    return np.ascontiguousarray(g[:T]), np.ascontiguousarray(p[:T])


def test_landmark_lip_sync_against_numpy(tiny, emb):
    g, p = aligned(tiny)
    want = ref_landmark_lip_sync(p, g, emb)
    a = lipbench.score(g, p, landmarks=emb["pkl"], faces=emb["faces"], metrics=["lip_sync"])
    b = lipbench.score(g, p, landmarks={"lmk_face_idx": emb["face_idx"], "lmk_b_coords": emb["bary"]},
                       faces=str(emb["obj"]), metrics=["lip_sync"])
    assert a["lip_sync"] == pytest.approx(want, rel=1e-9)
    assert b == a  # pickle or dict, array or mesh file: the same landmarks
    other = lipbench.score(g, p, landmarks=emb["pkl"], faces=emb["faces"], landmark_ids=(3, 7), metrics=["lip_sync"])
    assert other["lip_sync"] == pytest.approx(ref_landmark_lip_sync(p, g, emb, 3, 7), rel=1e-9)
    assert other["lip_sync"] != a["lip_sync"]
    # metrics=None includes lip_sync from the landmarks (no lip pair needed), with the other metrics
    allm = lipbench.score(g, p, landmarks=emb["pkl"], faces=emb["faces"], regions={"lips": tiny.regions["lips"]})
    assert allm["lip_sync"] == a["lip_sync"]
    assert allm["lip_max"] == pytest.approx(ref_lip_max(p, g, np.unique(tiny.regions["lips"])), rel=1e-9)


def test_landmarks_equal_cli_eval(tiny, emb):
    rc, out, err = run_cli("eval", "--data", tiny.data, "--pred", tiny.pred_dir, "--landmarks", emb["pkl"],
                           "--mesh", emb["obj"], "--metrics", "lip_sync", "--json", "-", "--quiet")
    assert rc == 0, err
    cli = json.loads(out)
    assert len(cli["sequences"]) == len(tiny.pred) >= 3
    s = lipbench.Scorer(landmarks=emb["pkl"], faces=emb["obj"], metrics=["lip_sync"], gt_fps=60)
    for q in cli["sequences"]:
        k = q["id"]
        one = lipbench.score(tiny.gt[k], tiny.pred[k], gt_fps=60, landmarks=emb["pkl"], faces=emb["obj"],
                             metrics=["lip_sync"])
        assert one["lip_sync"] == q["metrics"]["lip_sync"], k  # bit-identical through the JSON
        s.add(tiny.gt[k], tiny.pred[k], sequence_id=k)
    r = s.result()
    assert r["metrics"]["lip_sync"]["value"] == cli["metrics"]["lip_sync"]["value"]
    lp, lc = r["metrics"]["lip_sync"]["lip_distance"], cli["metrics"]["lip_sync"]["lip_distance"]
    assert lp["kind"] == lc["kind"] == "barycentric_landmarks"
    assert (lp["upper"], lp["lower"]) == (lc["upper"], lc["lower"]) == (45, 49)


def test_landmark_errors(tiny, emb):
    g, p = aligned(tiny)
    with pytest.raises(lipbench.InputError, match="faces: barycentric landmarks need the mesh faces"):
        lipbench.score(g, p, landmarks=emb["pkl"], metrics=["lip_sync"])
    with pytest.raises(lipbench.InputError, match="lip_pair or landmarks, not both"):
        lipbench.score(g, p, landmarks=emb["pkl"], faces=emb["faces"], lip_pair=(1, 2))
    with pytest.raises(lipbench.InputError, match=r"emb.pkl: lip landmarks: landmark 51 is outside \[0, 51\)"):
        lipbench.score(g, p, landmarks=emb["pkl"], faces=emb["faces"], landmark_ids=(45, 51))
    with pytest.raises(lipbench.InputError, match="only used with landmarks"):
        lipbench.score(g, p, faces=emb["faces"])
    small = emb["faces"].copy()
    small[emb["face_idx"][45]] = [0, 1, tiny.V + 5]  # a landmark vertex beyond V
    with pytest.raises(lipbench.InputError, match="upper lip landmark"):
        lipbench.score(g, p, landmarks=emb["pkl"], faces=small, metrics=["lip_sync"])
    with pytest.raises(FileNotFoundError):
        lipbench.score(g, p, landmarks=emb["dir"] / "missing.pkl", faces=emb["faces"])
    with pytest.raises(lipbench.InputError, match="lmk_face_idx"):
        lipbench.score(g, p, landmarks={"x": 1}, faces=emb["faces"])
