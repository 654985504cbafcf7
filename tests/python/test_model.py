"""lipbench.Model: any family through runner::load_model. On the committed tiny Imitator model it
equals lipbench.Imitator and `lipbench run` (same files, same bytes); the family properties; a
condition by name; bad arguments raise lipbench's errors naming the keyword."""
import os

import numpy as np
import pytest

import lipbench
from conftest import ROOT, run_cli
from test_imitator_read import write_wav

MODEL = os.path.join(ROOT, "tools", "models", "imitator_tiny.safetensors")


@pytest.fixture(scope="module")
def model():
    assert os.path.exists(MODEL), "the committed tiny model is missing: " + MODEL
    return lipbench.Model(MODEL)


def test_model_equals_imitator_and_cli_run(model, tmp_path):
    assert model.arch == "imitator" and model.dataset == "vocaset" and model.fps == 30.0
    assert model.num_conditions == 4 and model.files == [MODEL]
    V = model.vertice_dim // 3
    tmpl = np.random.default_rng(7).normal(0, 0.05, (V, 3)).astype(np.float32)
    np.save(tmp_path / "t.npy", tmpl)
    samples = write_wav(tmp_path / "a.wav", 1.2)
    rc, _, err = run_cli("run", "--model", MODEL, "--audio", tmp_path / "a.wav", "--template", tmp_path / "t.npy",
                         "--condition", "1", "--out", tmp_path / "p.npy")
    assert rc == 0, err
    cli = np.load(tmp_path / "p.npy")
    got = model.predict(samples, tmpl, condition=1)
    assert got.dtype == np.float32 and got.shape == cli.shape and got.shape[0] == model.output_frames(samples.size)
    assert np.array_equal(got, cli)
    assert np.array_equal(got, lipbench.Imitator(MODEL).predict(samples, tmpl, condition=1))
    assert np.array_equal(model.predict(str(tmp_path / "a.wav"), str(tmp_path / "t.npy"), condition=1), cli)
    # By name: the tiny model's config names no subjects; its 4 classes are `lipbench synth
    # --preset mini`'s training split, SynthTalk_000002_TA is index 1 (docs/RUNNER.md).
    assert np.array_equal(model.predict(samples, tmpl, condition="SynthTalk_000002_TA"), cli)
    assert not np.array_equal(model.predict(samples, tmpl, condition=0), cli)
    # --arch given as the file's own family: the same model.
    assert np.array_equal(lipbench.Model(MODEL, arch="imitator").predict(samples, tmpl, condition=1), cli)


def test_model_errors(model, tmp_path):
    V = model.vertice_dim // 3
    with pytest.raises(FileNotFoundError):
        lipbench.Model(tmp_path / "missing.pth")
    with pytest.raises(lipbench.InputError, match=r"^arch: 'wav2lip' is not a model family"):
        lipbench.Model(MODEL, arch="wav2lip")
    with pytest.raises(lipbench.InputError, match=r"^dataset: 'multiface'"):
        lipbench.Model(MODEL, dataset="multiface")
    with pytest.raises(lipbench.InputError, match=r"^vqvae: is for CodeTalker"):
        lipbench.Model(MODEL, vqvae=MODEL)
    with pytest.raises(lipbench.InputError, match="condition"):
        model.predict(np.zeros(16000, np.float32), np.zeros((V, 3)), condition=9)
    with pytest.raises(lipbench.InputError, match="condition"):
        model.predict(np.zeros(16000, np.float32), np.zeros((V, 3)), condition="Nobody")
    with pytest.raises(lipbench.InputError, match="template"):
        model.predict(np.zeros(16000, np.float32), np.zeros((V + 1, 3)))
    with pytest.raises(lipbench.InputError, match="too short"):
        model.predict(np.zeros(10, np.float32), np.zeros((V, 3)))
    np.save(tmp_path / "x.npy", np.zeros(3))
    with pytest.raises(lipbench.UnsupportedFormat):
        lipbench.Model(tmp_path / "x.npy")
