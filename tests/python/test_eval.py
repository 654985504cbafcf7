"""lipbench.eval against `lipbench eval --json` on the same files, and against numpy formulas."""
import json
import os

import numpy as np
import pytest

import lipbench
from conftest import run_cli, ref_lip_max, ref_l2_face, ref_lve_codetalker_sum


def cli_json(tmp_path, *args):
    out = tmp_path / "r.json"
    rc, _, err = run_cli("eval", *args, "--json", out, "--quiet")
    assert rc == 0, err
    return json.loads(out.read_text())


def strip_command(j):
    j = dict(j)
    j["lipbench"] = {k: v for k, v in j["lipbench"].items() if k != "command"}
    return j


def test_eval_equals_cli_json(tiny, tmp_path):
    cli = cli_json(tmp_path, "--data", tiny.data, "--pred", tiny.pred_dir)
    py = lipbench.eval(tiny.data, tiny.pred_dir)
    assert set(py) == set(cli)
    assert strip_command(py) == strip_command(cli)
    assert len(py["sequences"]) == len(tiny.pred)


def test_eval_split_and_metrics_equal_cli(tiny, tmp_path):
    cli = cli_json(tmp_path, "--data", tiny.data, "--pred", tiny.pred_dir, "--split", "train",
                   "--metrics", "lip_max,l2_face,lve_codetalker", "--lip-pair", "267,396")
    py = lipbench.eval(tiny.data, tiny.pred_dir, split="train", metrics=["lip_max", "l2_face", "lve_codetalker"],
                       lip_pair=(267, 396))
    assert strip_command(py) == strip_command(cli)
    assert sorted(py["metrics"]) == ["l2_face", "lip_max", "lve_codetalker"]


def test_eval_against_numpy(tiny):
    py = lipbench.eval(tiny.data, tiny.pred_dir, metrics="lip_max,l2_face,lve_codetalker")
    L = np.unique(tiny.regions["lips"])
    lm, lf, s, n = [], [], 0.0, 0
    for k in sorted(tiny.pred):
        g = tiny.gt[k][::2]
        p = tiny.pred[k]
        T = min(len(g), len(p))
        lm.append(ref_lip_max(p[:T], g[:T], L))
        lf.append(ref_l2_face(p[:T], g[:T]))
        a, b = ref_lve_codetalker_sum(p[:T], g[:T], L)
        s, n = s + a, n + b
    m = py["metrics"]
    assert m["lip_max"]["value"] == pytest.approx(np.mean(lm), rel=1e-9)
    assert m["l2_face"]["value"] == pytest.approx(np.mean(lf), rel=1e-9)
    assert m["lve_codetalker"]["value"] == pytest.approx(s / n, rel=1e-9)
    assert 0.5 < m["lip_max"]["value"] < 10  # mm: the 1 mm noise gives a few millimetres at the worst lip vertex


def test_eval_errors_are_typed_with_the_cli_message(tiny, tmp_path):
    missing = str(tmp_path / "nope")
    rc, _, err = run_cli("eval", "--data", missing, "--pred", tiny.pred_dir)
    assert rc == 2
    with pytest.raises(FileNotFoundError) as e:
        lipbench.eval(missing, tiny.pred_dir)
    assert isinstance(e.value, lipbench.Error) and isinstance(e.value, lipbench.InputError)
    assert "lipbench: " + str(e.value) == err.strip()
    assert e.value.file == missing

    rc, _, err = run_cli("eval", "--data", tiny.data, "--pred", tiny.pred_dir, "--metrics", "bogus")
    with pytest.raises(ValueError) as e:
        lipbench.eval(tiny.data, tiny.pred_dir, metrics="bogus")
    assert isinstance(e.value, lipbench.InputError)
    assert "lipbench: " + str(e.value) == err.strip()


def test_eval_mm_predictions_refused_like_cli(tiny, tmp_path):
    mm = tmp_path / "mm"
    mm.mkdir()
    for k, p in tiny.pred.items():
        np.save(mm / (k + ".npy"), (p * 1000).reshape(p.shape[0], -1))
    rc, _, err = run_cli("eval", "--data", tiny.data, "--pred", mm)
    assert rc == 2
    with pytest.raises(lipbench.InputError) as e:
        lipbench.eval(tiny.data, str(mm))
    assert "lipbench: " + str(e.value) == err.strip()
    assert "--pred-units mm" in str(e.value)
    ok = lipbench.eval(tiny.data, mm, pred_units="mm")  # a pathlib.Path works as well
    assert ok["metrics"]["lip_max"]["value"] > 0
