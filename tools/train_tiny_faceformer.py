#!/usr/bin/env python3
"""Trains a small FaceFormer (vocaset set-up, docs/MODEL.md "FaceFormer", narrow layers) on a
FaceFormer-layout dataset's train split (the synthetic `mini` set), CPU only, and writes it in the
official checkpoint format: torch.save of the state_dict under the official names and shapes
(EvelynFan/FaceFormer faceformer.py @ dfaea81), which `lipbench run --model FILE.pth` reads.

    lipbench synth --preset mini --out RAW && lipbench preprocess vocaset --raw RAW --out DATA
    train_tiny_faceformer.py --data DATA --out tools/models/faceformer_tiny.pth \
        [--seed 7] [--epochs 60] [--threads 1] [--max-minutes 15] [--val-every 5]
        [--aug-speed 0.9,0.95,1.05,1.1 --aug-prob 0.5] [--feat-dropout 0.1] [--w-style 1]
    train_tiny_faceformer.py predict --model M.pth --data DATA16 --split test --out DIR
        (the PyTorch prediction of a written checkpoint with the naive loop: every condition of the
        official test rule, files <id>_condition_<subject>.npy, meters)
    train_tiny_faceformer.py resample --data DATA --out DATA16
        (a copy of DATA whose wavs are 16 kHz 16-bit, resampled by reference_imitator.resample: the
        same samples for lipbench and this script, for the parity check)
    train_tiny_faceformer.py fixture --model M.pth --wav DATA16/wav/X.wav --out-wav W.wav --out-npy P.npy
        (the ctest's fixture: a piece of a 16 kHz wav and its PyTorch prediction, zero template, condition 2)
    (the committed model's command: tools/models/README.md)

The network is written here from the facts of docs/MODEL.md (lipbench's own code, not the official
one): the wav2vec 2.0 encoder of tools/reference_imitator.py (HuggingFace names; heads = width/64 as
lipbench infers them), CNN features interpolated 50 → 30 fps (int(T50/50·30) frames), the
`audio_feature_map`, the periodic positional encoding (period 30, buffer `PPE.pe` of 630 rows), one
post-LN nn.TransformerDecoderLayer (4 heads, FFN 2·D, ReLU) under the ALiBi-style temporal bias
(slopes 1/4, 1/16, 1/64, 1/256; −s·floor((t − j)/30), causal) and the alignment mask (frame t sees
memory frame t), style = obj_vector(one_hot) = token 0, token t+1 = vertice_map(vertice_map_r(out_t))
+ style.

- Training is autoregressive (as the official main.py trains, teacher_forcing=False), through a
  differentiable key/value-cached decoder that equals the naive loop (checked before training).
- Loss: MSE + 10·velocity MSE + 5·lip-vertex MSE against vertices_npy[::2] − template (both cut to
  the shorter), in mm², + --w-style × the spread of the style vectors (an unseen speaker is run
  with every training subject's style, so the subject-specific part is kept small).
- Regularisation (training only, the exported architecture is unchanged): speed perturbation and
  dropout on the decoder memory, as tools/train_tiny_imitator.py.
- Model selection (--val-every): the val split (an unseen subject) is predicted with every training
  condition and scored lip_max + lip_sync (mm, as lipbench eval computes them, each
  sequence-condition pair one item); the best state is written.
- Export: training works in mm; the 1e-3 is folded into vertice_map_r (weight and bias × 1e-3) and
  vertice_map's weight × 1e3 (it reads the offsets back), so the checkpoint predicts meters.
"""
import argparse
import json
import math
import os
import shutil
import sys
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference_imitator as ri  # noqa: E402
import train_common as tc  # noqa: E402

PERIOD = 30          # vocaset set-up
MAX_SEQ_LEN = 600    # the official buffers' length: PPE.pe has (600 // period + 1)·period rows
DEC_HEADS = 4        # hard-coded in the official class

# wav2vec 2.0, narrow: base kernels and strides (lipbench assumes the base strides), heads = H/64.
ENCODER = dict(ri.FULL, conv_dim=[64] * 7, hidden_size=64, num_layers=2, num_heads=1,
               intermediate_size=128, pos_conv_kernel=16, pos_conv_groups=4)


class PPE(nn.Module):
    """Periodic positional encoding: one period of sin/cos rows, repeated (buffer `pe`)."""

    def __init__(self, d):
        super().__init__()
        pos = torch.arange(PERIOD, dtype=torch.float32).unsqueeze(1)
        div = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
        pe = torch.zeros(PERIOD, d)
        pe[:, 0::2] = torch.sin(pos * div)
        pe[:, 1::2] = torch.cos(pos * div)
        self.register_buffer("pe", pe.unsqueeze(0).repeat(1, MAX_SEQ_LEN // PERIOD + 1, 1))


def slopes():
    return [0.25 ** (h + 1) for h in range(DEC_HEADS)]  # 1/4, 1/16, 1/64, 1/256


def temporal_bias(t):
    """(heads, t, t) additive mask: −s_h·floor((i − j)/period) for j ≤ i, −inf above the diagonal."""
    i = torch.arange(t).unsqueeze(1)
    j = torch.arange(t).unsqueeze(0)
    dist = torch.div(i - j, PERIOD, rounding_mode="floor").float()
    s = torch.tensor(slopes()).view(-1, 1, 1)
    bias = -s * dist
    return bias.masked_fill((j > i).unsqueeze(0), float("-inf"))


class TinyFaceFormer(nn.Module):
    def __init__(self, vertice_dim, subjects, feature_dim=64):
        super().__init__()
        self.cfg = ri.check_config(dict(ENCODER, feature_dim=feature_dim, vertice_dim=vertice_dim,
                                        num_identity_classes=subjects))
        d = feature_dim
        self.audio_encoder = ri.AudioEncoder(self.cfg)
        self.audio_feature_map = nn.Linear(self.cfg["hidden_size"], d)
        self.vertice_map = nn.Linear(vertice_dim, d)
        self.PPE = PPE(d)
        layer = nn.TransformerDecoderLayer(d_model=d, nhead=DEC_HEADS, dim_feedforward=2 * d, dropout=0.0,
                                           batch_first=True)
        self.transformer_decoder = nn.TransformerDecoder(layer, num_layers=1)
        self.vertice_map_r = nn.Linear(d, vertice_dim)
        self.obj_vector = nn.Linear(subjects, d, bias=False)


encode = tc.encode  # Imitator's audio encoder, as the tiny FaceFormer shares it


def decode_cached(model, memory, onehot):
    """Differentiable autoregressive decoder with a key/value cache → offsets (T30, V) in the
    model's units. Row t of every later pass equals row t of pass t (causal, the bias of (t, j)
    does not depend on the prefix), so each step runs once."""
    d = model.vertice_map.out_features
    hd = d // DEC_HEADS
    t30 = memory.shape[1]
    mem = memory[0]
    pe = model.PPE.pe[0]
    L = model.transformer_decoder.layers[0]
    W, b = L.multihead_attn.in_proj_weight, L.multihead_attn.in_proj_bias
    cross = L.multihead_attn.out_proj(mem @ W[2 * d:].T + b[2 * d:])  # one memory frame per row: weight 1
    style = model.obj_vector(onehot)  # (1, D)
    # the feedback vertice_map(vertice_map_r(y)) folded into one affine map (the same function)
    fw = model.vertice_map.weight @ model.vertice_map_r.weight
    fb = model.vertice_map.weight @ model.vertice_map_r.bias + model.vertice_map.bias
    sl = torch.tensor(slopes()).view(1, DEC_HEADS)
    Ks, Vs, outs = [], [], []
    tok = style
    for i in range(t30):
        x = tok + pe[i % PERIOD:i % PERIOD + 1]  # the buffer is one period repeated
        qkv = F.linear(x, L.self_attn.in_proj_weight, L.self_attn.in_proj_bias)[0]
        q = qkv[:d].view(DEC_HEADS, hd) / math.sqrt(hd)
        Ks.append(qkv[d:2 * d].view(1, DEC_HEADS, hd))
        Vs.append(qkv[2 * d:].view(1, DEC_HEADS, hd))
        K = torch.cat(Ks, 0)
        V = torch.cat(Vs, 0)
        dist = torch.div(i - torch.arange(i + 1), PERIOD, rounding_mode="floor").float().view(-1, 1)
        a = torch.softmax((K * q).sum(-1) - dist * sl, 0)  # (i+1, heads)
        o = (a.unsqueeze(-1) * V).sum(0).reshape(1, d)
        x = L.norm1(x + L.self_attn.out_proj(o))
        x = L.norm2(x + cross[i:i + 1])
        x = L.norm3(x + L.linear2(F.relu(L.linear1(x))))
        outs.append(x)
        tok = x @ fw.T + fb + style
    return model.vertice_map_r(torch.cat(outs, 0))


def predict_naive(model, audio, onehot):
    """The official loop as docs/MODEL.md describes it: at step i the decoder re-runs over tokens
    0..i (+ PPE) with the (heads, i+1, i+1) temporal bias and the alignment mask; the result is
    vertice_map_r of the last pass (offsets, T30 × V)."""
    with torch.no_grad():
        mem = encode(model, audio)
        t30 = mem.shape[1]
        style = model.obj_vector(onehot).unsqueeze(1)  # (1, 1, D)
        emb = style
        for i in range(t30):
            x = emb + model.PPE.pe[:, :emb.shape[1]]
            n = x.shape[1]
            mmask = torch.ones(n, t30, dtype=torch.bool)
            mmask[torch.arange(n), torch.arange(n)] = False
            y = model.transformer_decoder(x, mem, tgt_mask=temporal_bias(n), memory_mask=mmask)
            out = model.vertice_map_r(y)
            new = model.vertice_map(out[:, -1]).unsqueeze(1) + style
            emb = torch.cat([emb, new], 1)
        return out[0]


def official_state_dict(model):
    """The official names and shapes (faceformer.py's modules; PPE.pe is a buffer it saves)."""
    return {k: v.detach().clone().contiguous() for k, v in model.state_dict().items()}


def load_checkpoint(path):
    sd = torch.load(path, map_location="cpu")
    V = sd["vertice_map_r.weight"].shape[0]
    N = sd["obj_vector.weight"].shape[1]
    D = sd["vertice_map.weight"].shape[0]
    m = TinyFaceFormer(V, N, D)
    m.load_state_dict(sd, strict=True)
    m.eval()
    return m


def cmd_resample(argv):
    ap = argparse.ArgumentParser(prog="train_tiny_faceformer.py resample")
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    if os.path.exists(a.out):
        shutil.rmtree(a.out)
    shutil.copytree(a.data, a.out, ignore=shutil.ignore_patterns("wav"))
    os.makedirs(os.path.join(a.out, "wav"))
    for f in sorted(os.listdir(os.path.join(a.data, "wav"))):
        x, sr = ri.read_wav(os.path.join(a.data, "wav", f))
        y = ri.resample(x, sr, 16000)
        ri.write_wav(os.path.join(a.out, "wav", f), np.clip(np.round(y * 32768.0), -32768, 32767).astype(np.int16))
    print("wrote %s (16 kHz wavs)" % a.out)


def cmd_predict(argv):
    ap = argparse.ArgumentParser(prog="train_tiny_faceformer.py predict")
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--out", required=True)
    ap.add_argument("--threads", type=int, default=1)
    a = ap.parse_args(argv)
    torch.set_num_threads(a.threads)
    m = load_checkpoint(a.model)
    templates = tc.read_templates(a.data)
    train = [s for s, _ in tc.split_ids(a.data, "train")[1]]
    subjects = list(dict.fromkeys(train))
    os.makedirs(a.out, exist_ok=True)
    n = 0
    for subj, sid in tc.split_ids(a.data, a.split)[1]:
        x, sr = ri.read_wav(os.path.join(a.data, "wav", sid + ".wav"))
        if sr != 16000:
            raise SystemExit("%s: %d Hz; predict reads 16 kHz wavs (use `resample`)" % (sid, sr))
        conds = [subj] if subj in subjects else subjects  # the official test rule
        for c in conds:
            oh = torch.zeros(1, len(subjects))
            oh[0, subjects.index(c)] = 1.0
            off = predict_naive(m, x, oh).numpy()
            out = off + templates[subj].reshape(1, -1).astype(np.float32)
            np.save(os.path.join(a.out, "%s_condition_%s.npy" % (sid, c)), out.astype(np.float32))
            n += 1
    print("wrote %d predictions to %s" % (n, a.out))


def cmd_fixture(argv):
    """The ctest's expectation: a piece of one 16 kHz test wav (--start, --samples) and this script's PyTorch
    prediction of it (naive loop, zero template = the offsets, condition --condition)."""
    ap = argparse.ArgumentParser(prog="train_tiny_faceformer.py fixture")
    ap.add_argument("--model", required=True)
    ap.add_argument("--wav", required=True, help="a 16 kHz 16-bit wav (from `resample`)")
    ap.add_argument("--start", type=int, default=8000, help="first sample")
    ap.add_argument("--samples", type=int, default=8000)
    ap.add_argument("--condition", type=int, default=2)
    ap.add_argument("--out-wav", required=True)
    ap.add_argument("--out-npy", required=True)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    m = load_checkpoint(a.model)
    x, sr = ri.read_wav(a.wav)
    assert sr == 16000, "%s: %d Hz, expected 16000" % (a.wav, sr)
    piece = np.clip(np.round(x[a.start:a.start + a.samples] * 32768.0), -32768, 32767).astype(np.int16)
    ri.write_wav(a.out_wav, piece)
    oh = torch.zeros(1, m.obj_vector.in_features)
    oh[0, a.condition] = 1.0
    off = predict_naive(m, piece.astype(np.float32) / 32768.0, oh).numpy().astype(np.float32)
    np.save(a.out_npy, off)
    print("wrote %s (%d samples) and %s %s" % (a.out_wav, len(piece), a.out_npy, off.shape))


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "fixture":
        return cmd_fixture(sys.argv[2:])
    if len(sys.argv) > 1 and sys.argv[1] == "predict":
        return cmd_predict(sys.argv[2:])
    if len(sys.argv) > 1 and sys.argv[1] == "resample":
        return cmd_resample(sys.argv[2:])
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--epochs", type=int, default=60)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--max-minutes", type=float, default=15.0,
                    help="safety stop (a cut run is not reproducible)")
    ap.add_argument("--w-vel", type=float, default=10.0)
    ap.add_argument("--w-lip", type=float, default=5.0)
    ap.add_argument("--w-style", type=float, default=1.0)
    ap.add_argument("--val-every", type=int, default=5)
    ap.add_argument("--aug-speed", default="0.9,0.95,1.05,1.1")
    ap.add_argument("--aug-prob", type=float, default=0.5)
    ap.add_argument("--feat-dropout", type=float, default=0.1)
    a = ap.parse_args()
    rng = tc.start(a)

    templates = tc.read_templates(a.data)
    lips, lip_cols, pair = tc.read_lips(a.data)
    train = tc.split_ids(a.data, "train")[1]
    subjects = list(dict.fromkeys(s for s, _ in train))
    V = next(iter(templates.values())).shape[0]

    def onehot(c):
        oh = torch.zeros(1, len(subjects))
        oh[0, c] = 1.0
        return oh

    speeds = [float(v) for v in a.aug_speed.split(",") if v.strip()]
    seqs = []
    for subj, sid in train:
        tpl = templates[subj].reshape(1, -1).astype(np.float32)
        gt60 = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)
        variants = [(tc.load_audio(a.data, sid), torch.from_numpy((gt60[::2] - tpl) * 1000.0))]  # mm
        for r in speeds:
            variants.append((tc.load_audio(a.data, sid, r), torch.from_numpy((tc.speed_targets(gt60, r) - tpl) * 1000.0)))
        seqs.append((sid, onehot(subjects.index(subj)), variants))
    print("train sequences: %d (%s)" % (len(seqs), ", ".join(subjects)))
    vals = []
    for subj, sid in tc.split_ids(a.data, "val")[1] if a.val_every > 0 else []:
        tpl = templates[subj].reshape(1, -1).astype(np.float32)
        gt = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)[::2]
        vals.append((sid, tc.load_audio(a.data, sid), torch.from_numpy((gt - tpl) * 1000.0), tpl * 1000.0))
    print("val sequences: %d, each with the %d training conditions (model selection only)" % (len(vals), len(subjects)))

    model = TinyFaceFormer(V * 3, len(subjects))
    with torch.no_grad():  # vertice_map_r: zero weight (as the official init), bias = the mean offset
        mean_off = torch.cat([s[2][0][1] for s in seqs]).mean(0)
        model.vertice_map_r.weight.zero_()
        model.vertice_map_r.bias.copy_(mean_off)
        # the cached decoder equals the naive loop (with a non-zero motion decoder, so the feedback counts)
        probe = TinyFaceFormer(V * 3, len(subjects))
        probe.load_state_dict(model.state_dict())
        probe.vertice_map_r.weight.normal_(0, 0.05)
        x = seqs[0][2][0][0][:16000]
        d = (decode_cached(probe, encode(probe, x), onehot(1)) - predict_naive(probe, x, onehot(1))).abs().max().item()
    print("cached vs naive decoder max|Δ| = %.3g" % d)
    assert d < 1e-4

    def val_score():
        lm, ls = [], []
        with torch.no_grad():
            for sid, audio, off, tpl in vals:
                mem = encode(model, audio)
                for c in range(len(subjects)):
                    tc.val_lips(decode_cached(model, mem, onehot(c)), off, tpl, lips, pair, lm, ls)
        return tc.val_total(lm, ls)

    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    total = a.epochs * len(seqs)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / 50) * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, s / total)))))
    t0 = time.time()
    hist, best = [], None
    for ep in range(a.epochs):
        acc = np.zeros(4)
        for j in rng.permutation(len(seqs)):
            sid, oh, variants = seqs[j]
            audio, off = variants[0]
            if speeds and rng.random() < a.aug_prob:
                audio, off = variants[1 + int(rng.integers(len(speeds)))]
            pred = decode_cached(model, encode(model, audio, a.feat_dropout), oh)
            acc += tc.motion_step(pred, off, lip_cols, a, model.obj_vector.weight, 1, model.parameters(), opt, sched)
        acc /= len(seqs)
        hist.append(acc.tolist())
        el = time.time() - t0
        print("epoch %3d  loss %.4f  mse %.4f  vel %.5f  lip %.4f  (mm², %.0f s)" % (ep + 1, *acc, el), flush=True)
        if vals and ((ep + 1) % a.val_every == 0 or ep + 1 == a.epochs):
            vs = val_score()
            print("  val lip_max+lip_sync %.4f  lip_max %.4f  lip_sync %.4f mm" % vs, flush=True)
            if best is None or vs[0] < best[0]:
                best = (vs[0], ep + 1, {k: v.detach().clone() for k, v in model.state_dict().items()}, vs)
        if el > a.max_minutes * 60 * (ep + 2) / (ep + 1):
            print("time budget reached after %d epochs" % (ep + 1))
            break
    train_s = time.time() - t0
    if best is not None:
        model.load_state_dict(best[2])
        print("selected epoch %d (val lip_max+lip_sync %.4f, lip_max %.4f, lip_sync %.4f mm)" % (best[1], *best[3]))
    model.eval()
    with torch.no_grad():  # mm → m: the same function on meters
        model.vertice_map_r.weight.mul_(1e-3)
        model.vertice_map_r.bias.mul_(1e-3)
        model.vertice_map.weight.mul_(1e3)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    torch.save(official_state_dict(model), a.out)
    print("wrote %s (%.2f MB), training %.1f s" % (a.out, os.path.getsize(a.out) / 1e6, train_s))
    print("summary:", json.dumps({"seed": a.seed, "epochs": len(hist), "selected_epoch": best[1] if best else len(hist),
                                  "train_seconds": round(train_s, 1), "final": hist[-1], "train_subjects": subjects,
                                  "encoder": {k: ENCODER[k] for k in ("conv_dim", "hidden_size", "num_layers",
                                                                      "intermediate_size", "pos_conv_kernel",
                                                                      "pos_conv_groups")}}))


if __name__ == "__main__":
    main()
