#!/usr/bin/env python3
"""The official CodeTalker predict() at full size, for bench/codetalker_bench.sh.

    codetalker_official.py make --repo R --dataset vocaset|biwi --out DIR
        full-size random weights made with the official classes (stage 1 VQAutoEncoder and stage 2
        CodeTalker at the sizes of config/<dataset>/stage2.yaml, wav2vec 2.0 base), saved as the
        official base/baseTrainer.py save_checkpoint does: DIR/<dataset>_stage1.pth.tar and
        DIR/<dataset>_stage2.pth.tar; made at bench time, never committed
    codetalker_official.py run --repo R --dataset D --dir DIR --audio A.wav --template T.npy
                           --condition C --threads N --out P.npy
        prints "forward: S s, cpu C s" (predict() alone, after the model is built and loaded:
        wall time and the process's CPU time)

The official models/, base/ and utils/ are extracted from the repository R (a git dir of
Doubiiu/CodeTalker) at the commit tools/fixtures/codetalker_official.py pins and imported as
written, with its stand-ins: tools/fixtures/hf_stub's `transformers` (torchaudio's wav2vec 2.0)
and a two-pattern `einops`. Weights are the fixture script's seeded random values (its
randomise()), so the predicted offsets have a trained model's scale.
"""
import argparse
import os
import sys
import tempfile
import time
import types
import wave

import numpy as np
import torch

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tools", "fixtures"))
sys.path.insert(0, os.path.join(HERE, "..", "tools", "fixtures", "hf_stub"))
import codetalker_official as ct  # noqa: E402
import transformers  # noqa: E402  (the stub)

# config/BIWI/stage2.yaml and config/vocaset/stage2.yaml at the pinned commit.
FULL = {
    "vocaset": dict(dataset="vocaset", arch="stage1_vocaset", in_dim=15069, hidden_size=1024, num_hidden_layers=6,
                    num_attention_heads=8, intermediate_size=1536, face_quan_num=16, zquant_dim=64, n_embed=256,
                    feature_dim=1024, num_layers=6, n_head=4, period=30, train_subjects=ct.VOCASET_SUBJECTS),
    "biwi": dict(dataset="BIWI", arch="stage1_BIWI", in_dim=70110, hidden_size=1024, num_hidden_layers=6,
                 num_attention_heads=8, intermediate_size=1536, face_quan_num=8, zquant_dim=128, n_embed=256,
                 feature_dim=1024, num_layers=12, n_head=4, period=25, train_subjects=ct.BIWI_SUBJECTS),
}
SEEDS = {"vocaset": 5, "biwi": 6}


def build(repo, dataset, stage1_path):
    transformers.STUB_CONFIG = transformers.Wav2Vec2Config()  # wav2vec 2.0 base
    ct.install_einops()
    folder = tempfile.mkdtemp(prefix="codetalker-bench-")
    ct.extract(repo, folder)
    sys.path.insert(0, folder)
    ct.SETUPS[dataset] = FULL[dataset]
    a = ct.make_args(dataset, stage1_path)
    if dataset == "vocaset":
        from models.stage1_vocaset import VQAutoEncoder
    else:
        from models.stage1_BIWI import VQAutoEncoder
    from models.stage2 import CodeTalker
    from base.baseTrainer import save_checkpoint
    return a, VQAutoEncoder, CodeTalker, save_checkpoint


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("cmd", choices=["make", "run"])
    ap.add_argument("--repo", required=True)
    ap.add_argument("--dataset", required=True, choices=sorted(FULL))
    ap.add_argument("--dir", help="the folder of the two checkpoints (make: --out)")
    ap.add_argument("--out", required=True)
    ap.add_argument("--audio")
    ap.add_argument("--template")
    ap.add_argument("--condition", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    folder = a.out if a.cmd == "make" else a.dir
    s1, s2 = ("%s/%s_stage%d.pth.tar" % (folder, a.dataset, k) for k in (1, 2))
    args, VQAutoEncoder, CodeTalker, save_checkpoint = build(a.repo, a.dataset, s1)
    if a.cmd == "make":
        os.makedirs(folder, exist_ok=True)
        vq = VQAutoEncoder(args)
        ct.randomise(vq, SEEDS[a.dataset])
        save_checkpoint(vq, sav_path=folder, filename=os.path.basename(s1))  # {'state_dict': all}
        m = CodeTalker(args)  # loads the stage-1 file (stage2.py)
        ct.randomise(m, SEEDS[a.dataset] + 100, skip="autoencoder.")
        save_checkpoint(m, sav_path=folder, filename=os.path.basename(s2), stage=2)
        return
    m = CodeTalker(args)  # the stage-1 weights from s1, as the official code loads them
    state = torch.load(s2, map_location="cpu")["state_dict"]
    missing = [k for k in m.load_state_dict(state, strict=False).missing_keys if not k.startswith("autoencoder.")]
    assert not missing, missing
    m.eval()
    with wave.open(a.audio, "rb") as w:
        assert w.getframerate() == 16000 and w.getnchannels() == 1 and w.getsampwidth() == 2
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2")
    x = torch.from_numpy(ct.processor_input(pcm)).unsqueeze(0)
    tmpl = torch.from_numpy(np.load(a.template).astype(np.float32).reshape(1, -1))
    one_hot = torch.zeros(1, len(args.train_subjects.split()))
    one_hot[0, a.condition] = 1
    with torch.no_grad():
        t, c = time.perf_counter(), time.process_time()
        out = m.predict(x, tmpl, one_hot)
        dt, dc = time.perf_counter() - t, time.process_time() - c
    np.save(a.out, out.squeeze(0).numpy())
    print("forward: %.3f s, cpu %.3f s" % (dt, dc))


if __name__ == "__main__":
    main()
