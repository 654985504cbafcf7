"""lipbench.Model on an Imitator Lightning checkpoint (.ckpt written by torch.save, as
tools/fixtures/imitator_fixtures.py writes its `ckpt` case): its vertices equal PyTorch's (the
reference model tools/reference_imitator.py, run as the released loop) and those of the same
weights exported to a lipbench safetensors file; the yaml's train_subjects name the conditions."""
import json
import os
import sys

import numpy as np
import pytest

import lipbench
from conftest import ROOT

torch = pytest.importorskip("torch")
sys.path.insert(0, os.path.join(ROOT, "tools"))
sys.path.insert(0, os.path.join(ROOT, "tools", "fixtures"))
import reference_imitator as ri  # noqa: E402
import imitator_fixtures as fx  # noqa: E402

SUBJECTS = ["FaceTalk_170728_03272_TA", "FaceTalk_170904_00128_TA", "FaceTalk_170725_00137_TA",
            "FaceTalk_170915_00223_TA", "FaceTalk_170811_03274_TA", "FaceTalk_170913_03279_TA",
            "FaceTalk_170904_03276_TA", "FaceTalk_170912_03278_TA"]


@pytest.fixture(scope="module")
def case(tmp_path_factory):
    """A released-shaped checkpoint of a random tiny model, its yaml, its wav2vec2 config.json and
    the same weights as a lipbench model file (ri.save_model, first_token "style" as the exporter
    writes for a released checkpoint)."""
    torch.set_num_threads(1)
    d = tmp_path_factory.mktemp("ckpt")
    cfg = ri.preset("tiny", num_identity_classes=8, vertice_dim=150, first_token="style")
    model = ri.build_model(cfg, 23)
    torch.save({"epoch": 3, "global_step": 99, "pytorch-lightning_version": "1.5.10",
                "state_dict": fx.released_state_dict(model), "hyper_parameters": {"monitor": "val/net_loss"}},
               str(d / "model.ckpt"))
    (d / "config.yaml").write_text(fx.released_yaml(cfg, SUBJECTS))
    (d / "w2v.json").write_text(json.dumps(fx.wav2vec_config_json(cfg)))
    ri.save_model(model, str(d / "model.safetensors"))
    rng = np.random.default_rng(5)
    audio = (rng.standard_normal(24000) * 0.1).astype(np.float32)  # 1.5 s at 16 kHz
    template = (rng.standard_normal((50, 3)) * 0.05).astype(np.float32)
    return d, model, audio, template


def test_ckpt_predicts_as_pytorch_and_as_its_export(case):
    d, model, audio, template = case
    m = lipbench.Model(d / "model.ckpt", config=[str(d / "config.yaml"), str(d / "w2v.json")])
    assert m.arch == "imitator" and m.dataset == "vocaset" and m.num_conditions == 8
    assert m.files == [str(d / "model.ckpt")]
    for condition in (0, 5):
        want = ri.forward(model, audio, condition, template, trace=False)["vertices"]  # PyTorch, the released loop
        got = m.predict(audio, template, condition=condition)
        assert got.shape == want.shape and got.shape[0] == m.output_frames(audio.size) == 44  # int(74/50*30)
        assert float(np.abs(got.astype(np.float64) - want).max()) <= 2e-5
        exported = lipbench.Model(d / "model.safetensors").predict(audio, template, condition=condition)
        assert np.array_equal(got, exported)
    # The yaml names the one-hot's subjects: a condition by name is its index.
    assert np.array_equal(m.predict(audio, template, condition=SUBJECTS[5]), m.predict(audio, template, condition=5))


def test_ckpt_without_config_and_errors(case, tmp_path):
    d, model, audio, template = case
    # Without the wav2vec2 config the encoder's heads are hidden_size / 64 (at least 1), as
    # tools/export_imitator.py infers them: another model than the 4-head one trained.
    bare = lipbench.Model(d / "model.ckpt")
    assert bare.num_conditions == 8
    want = ri.forward(model, audio, 2, template, trace=False)["vertices"]
    assert float(np.abs(bare.predict(audio, template, condition=2).astype(np.float64) - want).max()) > 2e-5
    (tmp_path / "bad.yaml").write_text("model:\n  params:\n    nn_model_cfg:\n      params:\n        style_concat: True\n")
    with pytest.raises(lipbench.FormatError, match="style_concat: True is not supported"):
        lipbench.Model(d / "model.ckpt", config=str(tmp_path / "bad.yaml"))
