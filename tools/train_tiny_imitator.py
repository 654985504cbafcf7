#!/usr/bin/env python3
"""Trains a small Imitator (same architecture as docs/MODEL.md, narrow layers) on a FaceFormer-layout
dataset's train split (the synthetic `mini` set), CPU only, and exports it as a lipbench model file.

    lipbench synth --preset mini --out RAW && lipbench preprocess vocaset --raw RAW --out DATA
    train_tiny_imitator.py --data DATA --out tools/models/imitator_tiny.safetensors \
        [--seed 7] [--epochs 30] [--threads 1] [--max-minutes 12] [--pred-dir DIR --pred-split test]

- Training is autoregressive (as the released generalized training, train_teacher_forcing False):
  the decoder consumes its own outputs; a differentiable key/value-cached decoder (equal to the
  naive loop, checked before training) makes it affordable.
- Loss (seed, generalized training): MSE + 10·velocity MSE + 5·lip-vertex MSE, ground truth
  vertices_npy[::2] (60 → 30 fps) truncated to the prediction's length (both cut to the shorter).
  Losses are printed in mm² (offsets are computed internally in mm; the 1e-3 is folded into
  final_out_layer at export, so the exported model predicts meters).
- Condition one-hot = the subject's index in splits.json's train-subject list.
- Audio: the wav resampled to 16 kHz (reference_imitator.resample), normalised per utterance.
- With --pred-dir the exported model is reloaded and the split's predictions are written with the
  reference's naive loop as <subject>_<sentence>.npy (T30, V·3 float32) for `lipbench eval`.
"""
import argparse
import json
import math
import os
import pickle
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference_imitator as ri  # noqa: E402

MINI = dict(ri.FULL, conv_dim=[64] * 7, hidden_size=64, num_layers=2, num_heads=4,
            intermediate_size=128, pos_conv_kernel=16, pos_conv_groups=4, feature_dim=64,
            decoder_heads=4, decoder_ffn=128, decoder_layers=1)


def split_ids(data, split):
    with open(os.path.join(data, "splits.json")) as fh:
        sp = json.load(fh)[split]
    lo, hi = sp["sentences"]
    ids = []
    for s in sp["subjects"]:
        for n in range(lo, hi + 1):
            i = "%s_sentence%02d" % (s, n)
            if os.path.exists(os.path.join(data, "wav", i + ".wav")):
                ids.append((s, i))
    return sp["subjects"], ids


def load_audio(data, seq_id):
    x, sr = ri.read_wav(os.path.join(data, "wav", seq_id + ".wav"))
    return ri.resample(x, sr, 16000)


def encode(model, audio):
    """Differentiable audio encoder → memory (1, T30, F)."""
    x = torch.from_numpy(ri.normalise_audio(audio)).view(1, 1, -1)
    ae = model.audio_encoder
    cnn = ae.feature_extractor(x)
    t30 = ri.motion_frames(cnn.shape[2], model.cfg)
    interp = F.interpolate(cnn, size=t30, mode="linear", align_corners=True)
    enc = ae.encoder(ae.feature_projection(interp.transpose(1, 2)))
    return model.audio_feature_map(enc)


def decode_cached(model, memory):
    """Differentiable autoregressive decoder with a key/value cache (docs/MODEL.md, tokens start at 0)."""
    cfg = model.cfg
    f, nh = cfg["feature_dim"], cfg["decoder_heads"]
    hd = f // nh
    t30 = memory.shape[1]
    mem = memory[0]
    pe = ri.positional_table(t30, f, cfg["positional_encoding"])
    layers = model.transformer_decoder.layers
    cross = []
    for L in layers:
        W, b = L.multihead_attn.in_proj_weight, L.multihead_attn.in_proj_bias
        v = mem @ W[2 * f:].T + b[2 * f:]
        cross.append(L.multihead_attn.out_proj(v))
    caches = [([], []) for _ in layers]
    tok = torch.zeros(1, f)
    outs = []
    for i in range(t30):
        x = tok + pe[i:i + 1]
        for li, L in enumerate(layers):
            qkv = F.linear(x, L.self_attn.in_proj_weight, L.self_attn.in_proj_bias)[0]
            q = qkv[:f].view(nh, hd) / math.sqrt(hd)
            caches[li][0].append(qkv[f:2 * f].view(1, nh, hd))
            caches[li][1].append(qkv[2 * f:].view(1, nh, hd))
            K = torch.cat(caches[li][0], 0)  # (t, nh, hd)
            V = torch.cat(caches[li][1], 0)
            a = torch.softmax((K * q).sum(-1), 0)  # (t, nh), elementwise (tiny sizes)
            o = (a.unsqueeze(-1) * V).sum(0).reshape(1, f)
            x = L.norm1(x + L.self_attn.out_proj(o))
            x = L.norm2(x + cross[li][i:i + 1])
            x = L.norm3(x + L.linear2(F.relu(L.linear1(x))))
        outs.append(x)
        tok = x
    return torch.cat(outs, 0)


def predict_mm(model, memory, onehot):
    vis = decode_cached(model, memory)
    return model.vertice_map_r(vis + model.obj_vector(onehot))  # offsets in mm (training scale)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--threads", type=int, default=1,
                    help="1 is fastest here: the decoder is many tiny ops")
    ap.add_argument("--max-minutes", type=float, default=12.0,
                    help="safety stop (a cut run is not reproducible: the defaults finish in ~5 min)")
    ap.add_argument("--w-vel", type=float, default=10.0)
    ap.add_argument("--w-lip", type=float, default=5.0)
    ap.add_argument("--pred-dir")
    ap.add_argument("--pred-split", default="test")
    ap.add_argument("--pred-condition", type=int, default=2)
    a = ap.parse_args()
    print("command:", " ".join([os.path.basename(sys.argv[0])] + sys.argv[1:]))
    print("seed:", a.seed)
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    rng = np.random.default_rng(a.seed)

    with open(os.path.join(a.data, "templates.pkl"), "rb") as fh:
        templates = pickle.load(fh, encoding="latin1")
    with open(os.path.join(a.data, "regions.json")) as fh:
        lips = np.asarray(json.load(fh)["regions"]["lips"], np.int64)
    subjects, train = split_ids(a.data, "train")
    V = next(iter(templates.values())).shape[0]
    cfg = ri.check_config(dict(MINI, num_identity_classes=len(subjects), vertice_dim=V * 3))
    print("config:", json.dumps(cfg))

    seqs = []
    for subj, sid in train:
        audio = load_audio(a.data, sid)
        gt = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)[::2]
        off = (gt - templates[subj].reshape(1, -1).astype(np.float32)) * 1000.0  # mm
        oh = torch.zeros(1, len(subjects))
        oh[0, subjects.index(subj)] = 1.0
        seqs.append((sid, audio, torch.from_numpy(off), oh))
    print("train sequences: %d (%s)" % (len(seqs), ", ".join(subjects)))

    model = ri.Imitator(cfg)
    with torch.no_grad():  # released init of the motion decoder: zero final layer; bias = mean offset
        mean_off = torch.cat([s[2] for s in seqs]).mean(0)
        model.vertice_map_r.final_out_layer.weight.zero_()
        model.vertice_map_r.final_out_layer.bias.copy_(mean_off)
    model.train()  # no dropout anywhere; train() vs eval() makes no difference

    # the cached decoder equals the reference's naive loop
    with torch.no_grad():
        mem = encode(model, seqs[0][1][:16000])
        d = (decode_cached(model, mem) - ri.run_decoder_naive(model, mem)).abs().max().item()
    print("cached vs naive decoder max|Δ| = %.3g" % d)
    assert d < 1e-4

    lip_cols = torch.from_numpy(np.stack([lips * 3, lips * 3 + 1, lips * 3 + 2], 1).reshape(-1))
    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    total_steps = a.epochs * len(seqs)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / 50) * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, s / total_steps)))))
    t0 = time.time()
    hist = []
    for ep in range(a.epochs):
        order = rng.permutation(len(seqs))
        acc = np.zeros(4)
        for j in order:
            sid, audio, off, oh = seqs[j]
            pred = predict_mm(model, encode(model, audio), oh)
            n = min(pred.shape[0], off.shape[0])
            p, y = pred[:n], off[:n]
            l_mse = F.mse_loss(p, y)
            l_vel = F.mse_loss(p[1:] - p[:-1], y[1:] - y[:-1])
            l_lip = F.mse_loss(p[:, lip_cols], y[:, lip_cols])
            loss = l_mse + a.w_vel * l_vel + a.w_lip * l_lip
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
            opt.step()
            sched.step()
            acc += [loss.item(), l_mse.item(), l_vel.item(), l_lip.item()]
        acc /= len(seqs)
        hist.append(acc.tolist())
        el = time.time() - t0
        print("epoch %3d  loss %.4f  mse %.4f  vel %.5f  lip %.4f  (mm², %.0f s)" % (ep + 1, *acc, el),
              flush=True)
        if el > a.max_minutes * 60 * (ep + 2) / (ep + 1):  # next epoch would exceed the budget
            print("time budget reached after %d epochs" % (ep + 1))
            break
    train_s = time.time() - t0

    model.eval()
    with torch.no_grad():
        model.vertice_map_r.final_out_layer.weight.mul_(1e-3)  # mm → m
        model.vertice_map_r.final_out_layer.bias.mul_(1e-3)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    ri.save_model(model, a.out)
    print("wrote %s (%.2f MB), training %.1f s, final epoch loss %.4f mse %.4f vel %.5f lip %.4f mm²"
          % (a.out, os.path.getsize(a.out) / 1e6, train_s, *hist[-1]))
    summary = {"seed": a.seed, "epochs": len(hist), "train_seconds": round(train_s, 1),
               "final": dict(zip(["loss", "mse", "vel", "lip"], hist[-1])), "config": cfg,
               "train_subjects": subjects}
    print("summary:", json.dumps(summary))

    if a.pred_dir:
        m = ri.load_model(a.out)
        _, ids = split_ids(a.data, a.pred_split)
        os.makedirs(a.pred_dir, exist_ok=True)
        for subj, sid in ids:
            res = ri.forward(m, load_audio(a.data, sid), a.pred_condition, templates[subj], trace=False)
            np.save(os.path.join(a.pred_dir, sid + ".npy"), res["vertices"].astype(np.float32))
        print("wrote %d predictions of split %s (condition %d) to %s"
              % (len(ids), a.pred_split, a.pred_condition, a.pred_dir))


if __name__ == "__main__":
    main()
