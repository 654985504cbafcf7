"""lipbench.eval of parameter predictions (pred_params=, basis=) against `lipbench eval --json` and numpy."""
import json
import os
import sys

import numpy as np

import lipbench
from conftest import ROOT, run_cli

sys.path.insert(0, os.path.join(ROOT, "tools", "fixtures"))
import blendshape_fixtures  # noqa: E402


def test_eval_blendshapes_equals_cli_and_numpy(tmp_path):
    b = blendshape_fixtures.write(str(tmp_path))
    args = dict(data_fps=30, pred_fps=30, subject="s01", regions=os.path.join(b, "lips.txt"), lip_pair=(0, 1),
                metrics=["lip_max", "mve"])
    py = lipbench.eval(os.path.join(b, "gt"), os.path.join(b, "pred"), pred_params="blendshapes:emotalk",
                       basis=os.path.join(b, "basis.npz"), **args)
    out = tmp_path / "r.json"
    rc, _, err = run_cli("eval", "--data", os.path.join(b, "gt"), "--pred", os.path.join(b, "pred"), "--data-fps", "30",
                         "--pred-fps", "30", "--subject", "s01", "--regions", os.path.join(b, "lips.txt"), "--lip-pair",
                         "0,1", "--metrics", "lip_max,mve", "--pred-params", "blendshapes:emotalk", "--basis",
                         os.path.join(b, "basis.npz"), "--json", out, "--quiet")
    assert rc == 0, err
    cli = json.loads(out.read_text())
    assert py["metrics"] == cli["metrics"]
    assert py["pred"]["params"] == cli["pred"]["params"]
    # numpy's float64 vertices of the weights are the ground truth: the float32 sum is within 1e-7 m
    assert py["metrics"]["mve"]["value"] < 1e-7
    # the basis's rows named by basis_channels (a list), the weights' columns by a file
    shuffled = lipbench.eval(os.path.join(b, "gt"), os.path.join(b, "pred_shuffled"),
                             pred_params="blendshapes:@" + os.path.join(b, "channels_shuffled.txt"),
                             basis=os.path.join(b, "basis.npz"), basis_channels=blendshape_fixtures.NAMES, **args)
    assert shuffled["metrics"]["mve"]["value"] == py["metrics"]["mve"]["value"]


def test_eval_blendshapes_refusal_names_the_basis(tmp_path):
    b = blendshape_fixtures.write(str(tmp_path))
    try:
        lipbench.eval(os.path.join(b, "gt"), os.path.join(b, "pred"), data_fps=30, pred_fps=30, subject="s01",
                      regions=os.path.join(b, "lips.txt"), lip_pair=(0, 1), pred_params="blendshapes:emotalk",
                      basis=os.path.join(b, "bad", "missing"))
    except lipbench.InputError as e:
        assert "missing tongueOut" in str(e)
        assert os.path.join(b, "bad", "missing") in str(e)
    else:
        raise AssertionError("not refused")
    assert np.load(os.path.join(b, "pred", "s01_a.npy")).shape == (6, 52)
