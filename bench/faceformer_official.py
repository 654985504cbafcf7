#!/usr/bin/env python3
"""The official FaceFormer predict() at full size, for bench/faceformer_bench.sh.

    faceformer_official.py make --repo R --dataset vocaset|biwi --out M.pth
        full-size random weights (wav2vec 2.0 base, vertice_dim 15069 / 70110, the official
        feature_dim and period) in the official class's state_dict format; made at bench time,
        never committed
    faceformer_official.py run --repo R --dataset D --model M.pth --audio A.wav --template T.npy
                           --condition C --threads N --out P.npy
        prints "forward: S s, cpu C s" (predict() alone, after the model is built and loaded:
        wall time and the process's CPU time)

The official faceformer.py and wav2vec.py are extracted from the repository R (a git dir of
EvelynFan/FaceFormer) at the commit tools/fixtures/faceformer_official.py pins, as written (no edit:
the encoder is 768 wide), with tools/fixtures/hf_stub's `transformers` (torchaudio's wav2vec 2.0).
"""
import argparse
import os
import sys
import tempfile
import time
import wave

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tools", "fixtures"))
sys.path.insert(0, os.path.join(HERE, "..", "tools", "fixtures", "hf_stub"))
import faceformer_official as ff  # noqa: E402
import transformers  # noqa: E402  (the stub)

FULL = {"vocaset": 15069, "biwi": 70110}


def build(repo, dataset):
    transformers.STUB_CONFIG = transformers.Wav2Vec2Config()  # wav2vec 2.0 base
    folder = tempfile.mkdtemp(prefix="faceformer-bench-")
    ff.extract(repo, folder, reduced_width=False)
    official = ff.load_official(folder, "bench")
    name, _, fdim, period, subjects, seed = ff.SETUPS[dataset]
    import types
    args = types.SimpleNamespace(dataset=name, vertice_dim=FULL[dataset], feature_dim=fdim, period=period,
                                 train_subjects=subjects, device="cpu")
    torch.manual_seed(seed)
    return official.Faceformer(args), seed


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cmd", choices=["make", "run"])
    ap.add_argument("--repo", required=True)
    ap.add_argument("--dataset", required=True, choices=sorted(FULL))
    ap.add_argument("--model")
    ap.add_argument("--out", required=True)
    ap.add_argument("--audio")
    ap.add_argument("--template")
    ap.add_argument("--condition", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    model, seed = build(a.repo, a.dataset)
    if a.cmd == "make":
        ff.randomise(model, seed, feedback_std=4.0 * (60.0 / FULL[a.dataset]) ** 0.5)
        torch.save(model.state_dict(), a.out)
        return
    model.load_state_dict(torch.load(a.model, map_location="cpu"))
    model.eval()
    with wave.open(a.audio, "rb") as w:
        assert w.getframerate() == 16000 and w.getnchannels() == 1 and w.getsampwidth() == 2
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
    x = ff.processor_input(pcm.astype(np.float32) / 32768.0)
    tmpl = torch.from_numpy(np.load(a.template).astype(np.float32).reshape(1, -1))
    one_hot = torch.zeros(1, model.obj_vector.weight.shape[1])
    one_hot[0, a.condition] = 1
    with torch.no_grad():
        t, c = time.perf_counter(), time.process_time()
        out = model.predict(x, tmpl, one_hot)
        dt, dc = time.perf_counter() - t, time.process_time() - c
    np.save(a.out, out.squeeze(0).numpy())
    print("forward: %.3f s, cpu %.3f s" % (dt, dc))


if __name__ == "__main__":
    main()
