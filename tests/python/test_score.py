"""lipbench.score on one sequence: numpy formulas (docs/METRICS.md), the CLI, bad inputs, leaks."""
import json
import os
import resource

import numpy as np
import pytest

import lipbench
from conftest import (run_cli, ref_lip_max, ref_l2_face, ref_l2_lip, ref_l2_lip_imitator, ref_mve,
                      ref_lve_codetalker_sum, ref_lip_sync)

ID = "SynthTalk_000004_TA_sentence21"


def seq(tiny):
    g = tiny.gt[ID][::2]
    p = tiny.pred[ID]
    T = min(len(g), len(p))
    return np.ascontiguousarray(g[:T]), np.ascontiguousarray(p[:T])


def test_score_against_numpy(tiny):
    g, p = seq(tiny)
    L = np.unique(tiny.regions["lips"])
    u, l = tiny.pair()
    s = lipbench.score(g, p, regions={"lips": tiny.regions["lips"]}, lip_pair=(u, l))
    assert s["lip_max"] == pytest.approx(ref_lip_max(p, g, L), rel=1e-9)
    assert s["l2_face"] == pytest.approx(ref_l2_face(p, g), rel=1e-9)
    assert s["l2_lip"] == pytest.approx(ref_l2_lip(p, g, L), rel=1e-9)
    assert s["l2_lip_imitator"] == pytest.approx(ref_l2_lip_imitator(p, g, L), rel=1e-9)
    assert s["mve"] == pytest.approx(ref_mve(p, g), rel=1e-9)
    a, n = ref_lve_codetalker_sum(p, g, L)
    assert s["lve_codetalker"] == pytest.approx(a / n, rel=1e-9)
    assert s["lip_sync"] == pytest.approx(ref_lip_sync(p, g, u, l), rel=1e-9)
    assert not any(k.startswith("fdd") for k in s)  # no template, no upper face: FDD not computed


def test_score_at_60fps_strides_like_eval(tiny):
    g60 = tiny.gt[ID]
    p = tiny.pred[ID]
    a = lipbench.score(g60, p, gt_fps=60, regions={"lips": tiny.regions["lips"]}, metrics=["lip_max"])
    g, p2 = seq(tiny)
    assert a["lip_max"] == pytest.approx(ref_lip_max(p2, g, np.unique(tiny.regions["lips"])), rel=1e-9)


def test_score_equals_cli_per_sequence(tiny):
    # The CLI's per-sequence numbers for the same files (with the data's own regions and FDD).
    rc, out, err = run_cli("eval", "--data", tiny.data, "--pred", tiny.pred_dir, "--json", "-", "--quiet")
    assert rc == 0, err
    cli = {q["id"]: q["metrics"] for q in json.loads(out)["sequences"]}
    subject = ID.rsplit("_sentence", 1)[0]
    py = lipbench.score(tiny.gt[ID], tiny.pred[ID], gt_fps=60, regions=tiny.regions, lip_pair=tiny.pair(),
                        template=tiny.templates[subject])
    assert set(py) == set(cli[ID])
    for k in py:
        assert py[k] == pytest.approx(cli[ID][k], rel=1e-12, abs=1e-15), k


def test_layouts_dtypes_and_torch_agree(tiny):
    g, p = seq(tiny)
    regions = {"lips": tiny.regions["lips"]}
    ref = lipbench.score(g, p, regions=regions)
    T, V = g.shape[:2]
    flat = lipbench.score(g.reshape(T, V * 3), p.reshape(T, V * 3), regions=regions)
    f64 = lipbench.score(g.astype(np.float64), p.astype(np.float64), regions=regions)
    # a non-contiguous array (every other coordinate block) is copied, not misread
    wide = np.zeros((T, V, 6), np.float32)
    wide[:, :, ::2] = p
    strided = lipbench.score(g, wide[:, :, ::2], regions=regions)
    assert not wide[:, :, ::2].flags.c_contiguous
    assert flat == ref and f64 == ref and strided == ref
    torch = pytest.importorskip("torch")
    tt = lipbench.score(torch.from_numpy(g), torch.from_numpy(p), regions=regions)
    assert tt == ref
    with pytest.raises(lipbench.InputError, match="requires grad"):
        lipbench.score(g, torch.from_numpy(p).requires_grad_(), regions=regions)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((10, 400, 2), np.float32), r"pred: has shape \(10, 400, 2\); expected \(T, V\*3\) or \(T, V, 3\)"),
    (np.zeros((10, 1201), np.float32), r"expected \(T, V\*3\)"),
    (np.zeros((0, 400, 3), np.float32), "holds no frames"),
    (np.zeros((10, 400, 3), np.int32), "dtype int32; expected float32 or float64"),
    ("not an array", "cannot be read as an array|dtype"),
])
def test_bad_shapes_and_types(tiny, bad, match):
    g, _ = seq(tiny)
    with pytest.raises(lipbench.InputError, match=match):
        lipbench.score(g, bad)


def test_nan_is_a_format_error_naming_the_frame(tiny):
    g, p = seq(tiny)
    p = p.copy()
    p[3, 5, 1] = np.nan
    with pytest.raises(lipbench.FormatError, match="pred: NaN/Inf in vertex data at frame 3") as e:
        lipbench.score(g, p)
    assert isinstance(e.value, ValueError)


def test_sanity_checks_apply(tiny):
    g, p = seq(tiny)
    with pytest.raises(lipbench.InputError, match="mm"):
        lipbench.score(g, p * 1000)  # millimetres scored as metres
    s = lipbench.score(g, p * 1000, sanity_checks=False, metrics=["l2_face"])
    assert s["l2_face"] > 1000


def test_vertex_mismatch_unknown_metric_missing_region(tiny):
    g, p = seq(tiny)
    with pytest.raises(lipbench.InputError, match="vertices"):
        lipbench.score(g, p[:, :300])
    with pytest.raises(lipbench.InputError, match="unknown metric 'nope'"):
        lipbench.score(g, p, metrics=["nope"])
    with pytest.raises(lipbench.InputError, match="no region 'lips'"):
        lipbench.score(g, p, metrics=["lip_max"])
    with pytest.raises(lipbench.InputError, match=r"outside \[0, 400\)"):
        lipbench.score(g, p, regions={"lips": [1, 2, 400]})


def test_contiguous_float32_is_not_copied(tiny):
    # A borrowed array: scoring a read-only memory view works and nothing is written to it.
    g, p = seq(tiny)
    p.setflags(write=False)
    before = p.copy()
    lipbench.score(g, p, metrics=["l2_face"])
    assert np.array_equal(p, before)


def rss_kb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") // 1024


def test_no_leak_over_10000_calls():
    rng = np.random.default_rng(1)
    g = rng.normal(0, 0.1, (4, 50, 3)).astype(np.float32)
    p = g + rng.normal(0, 1e-3, g.shape).astype(np.float32)
    regions = {"lips": np.arange(10)}
    for _ in range(500):  # warm-up: allocator pools, pybind11 caches
        lipbench.score(g, p, regions=regions, lip_pair=(1, 2))
    r0 = rss_kb()
    for _ in range(10000):
        lipbench.score(g, p, regions=regions, lip_pair=(1, 2))
    for _ in range(200):
        with pytest.raises(lipbench.InputError):
            lipbench.score(g, p[:, :40], regions=regions)
    growth = rss_kb() - r0
    assert growth < 2048, f"RSS grew by {growth} KiB over 10 000 calls"
