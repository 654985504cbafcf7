"""lipbench.Scorer: sequences added one by one give the eval dict of `lipbench eval --json`."""
import json

import numpy as np
import pytest

import lipbench
from conftest import run_cli, ref_lip_max


def test_scorer_result_equals_cli(tiny):
    rc, out, err = run_cli("eval", "--data", tiny.data, "--pred", tiny.pred_dir, "--json", "-", "--quiet")
    assert rc == 0, err
    cli = json.loads(out)
    s = lipbench.Scorer(regions=tiny.regions, lip_pair=tiny.pair(), gt_fps=60)
    for k in sorted(tiny.pred):
        s.add(tiny.gt[k], tiny.pred[k], sequence_id=k, subject=k.rsplit("_sentence", 1)[0],
              template=tiny.templates[k.rsplit("_sentence", 1)[0]])
    assert len(s) == len(tiny.pred)
    r = s.result()
    assert set(r) == set(cli)  # the same top-level keys
    assert list(r["metrics"]) == list(cli["metrics"])
    for m, v in cli["metrics"].items():
        assert r["metrics"][m]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), m
        for key in ("unit", "dialect", "aggregation", "alignment", "better"):
            assert r["metrics"][m].get(key) == v.get(key), (m, key)
        if "region" in v:  # the same indices (size, hash); only "source" differs: a file vs arrays
            drop = lambda d: {k: x for k, x in d.items() if k != "source"}  # noqa: E731
            assert drop(r["metrics"][m]["region"]) == drop(v["region"]), m
            assert r["metrics"][m]["region"]["source"] == "regions"
    assert [q["id"] for q in r["sequences"]] == [q["id"] for q in cli["sequences"]]
    for a, b in zip(r["sequences"], cli["sequences"]):
        assert a["frames"] == b["frames"] and a["frames_dropped"] == b["frames_dropped"]
        assert a["metrics"] == pytest.approx(b["metrics"], rel=1e-12, abs=1e-15)


def test_scorer_mean_over_sequences_numpy(tiny):
    L = np.unique(tiny.regions["lips"])
    s = lipbench.Scorer(regions={"lips": L}, metrics="lip_max")
    vals = []
    for k in sorted(tiny.pred):
        g, p = tiny.gt[k][::2], tiny.pred[k]
        T = min(len(g), len(p))
        vals.append(ref_lip_max(p[:T], g[:T], L))
        per = s.add(g, p, sequence_id=k)
        assert per["lip_max"] == pytest.approx(vals[-1], rel=1e-9)
    assert s.result()["metrics"]["lip_max"]["value"] == pytest.approx(np.mean(vals), rel=1e-9)


def test_scorer_errors(tiny):
    s = lipbench.Scorer(metrics="l2_face")
    with pytest.raises(lipbench.InputError, match="no sequences"):
        s.result()
    g = tiny.pred["SynthTalk_000004_TA_sentence21"]
    s.add(g, g, sequence_id="a")
    with pytest.raises(lipbench.InputError, match="'a' was already added"):
        s.add(g, g, sequence_id="a")
    with pytest.raises(lipbench.InputError, match="vertices"):
        s.add(g[:, :10], g[:, :10], sequence_id="b")
    assert len(s) == 1  # failed adds leave the scorer as it was
    assert s.result()["metrics"]["l2_face"]["value"] == 0.0
