#!/usr/bin/env python3
"""Trains a small CodeTalker (vocaset set-up, docs/MODEL.md "CodeTalker", narrow layers) on a
FaceFormer-layout dataset's train split (the synthetic `mini` set), CPU only: stage 1 (the VQ-VAE of
motion codes), then stage 2 (audio → codes, the VQ-VAE frozen). Both are written in the official
checkpoint format (Doubiiu/CodeTalker @ 1b7cb95: torch.save of {'state_dict': ...} under the
official names and shapes; stage 2 without its `autoencoder.*` tensors, as base/baseTrainer.py's
save_checkpoint(stage=2) drops them), which `lipbench run --model X_stage2.pth.tar` reads (the
VQ-VAE is found beside it as X_stage1.pth.tar).

    lipbench synth --preset mini --out RAW && lipbench preprocess vocaset --raw RAW --out DATA
    train_tiny_codetalker.py --data DATA --out tools/models/codetalker_tiny_stage2.pth.tar \
        [--seed 7] [--epochs1 150] [--epochs2 60] [--threads 1] [--val-every 5]
        (writes the stage-1 file beside it: codetalker_tiny_stage1.pth.tar)
    train_tiny_codetalker.py predict --model X_stage2.pth.tar --data DATA16 --split test --out DIR
        (the PyTorch prediction of written checkpoints, the official loop as docs/MODEL.md describes
        it: every condition of the official test rule, files <id>_condition_<subject>.npy, meters)
    train_tiny_codetalker.py fixture --model X_stage2.pth.tar --wav W16.wav --out-wav W.wav --out-npy P.npy
        (the ctest's fixture: 0.5 s of audio and its PyTorch prediction, zero template, condition 2)
    (DATA16: `train_tiny_faceformer.py resample`; the committed model's command: tools/models/README.md)

The network is written here from docs/MODEL.md "CodeTalker" and the facts it cites (lipbench's own
code, not the official one):
- stage 1 (`VQAutoEncoder`, vocaset): encoder = Linear(V, H) + LeakyReLU 0.2, Conv1d(H, H, 5,
  replicate padding) + LeakyReLU + InstanceNorm (no affine), Linear(H, H), + pe[0] (the positional
  encoding indexed by the batch axis), a pre-LN transformer (attention without qkv bias, scale
  H^-0.5, 8 heads; MLP with tanh GELU); the output is cut into face_quan_num codes of zquant_dim per
  frame and quantised to the nearest codebook row (straight-through); the decoder mirrors it
  (Conv1d block, Linear, + pe[0], transformer, Linear(H, V)). On vocaset face_quan_num·zquant_dim = H.
- stage 2 (`CodeTalker`): the wav2vec 2.0 encoder (tools/reference_imitator.py's modules,
  HuggingFace names; 12 heads, as lipbench assumes for CodeTalker), CNN features interpolated
  50 → 30 fps, audio_feature_map, FaceFormer's periodic positional encoding, temporal bias and
  alignment mask (tools/train_tiny_faceformer.py), nn.TransformerDecoder (4 heads, FFN 2·D, ReLU,
  post-LN), feat_map (no bias), learnable_style_emb; trained in one parallel pass per step (the
  official config's teacher_forcing True), whose inputs are the ground truth or, with probability
  --ar-prob, what the autoregressive loop fed back (scheduled sampling: teacher forcing alone left
  the loop drifting); loss = motion MSE + reg MSE (feat_out vs the VQ-VAE's codes of the ground
  truth) + lip and velocity terms; inference is the official autoregressive loop.
- Training works in mm; at export the 1e-3 is folded into the weights (encoder.vertice_mapping ×1e3,
  decoder.vertice_map_reverse ×1e-3, stage-2 vertice_map ×1e3: the same function in meters).
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference_imitator as ri  # noqa: E402
import train_tiny_faceformer as tff  # noqa: E402
import train_common as tc  # noqa: E402

VQ_HEADS = 8        # num_attention_heads of the released stage-1 configs (lipbench assumes it)
S2_HEADS = 4        # the biased mask's head count
NEG = 0.2           # NETWORK.neg
PE_ROWS = 5000      # PositionalEncoding(max_len=5000)

ENCODER = dict(ri.FULL, conv_dim=[32] * 7, hidden_size=48, num_layers=1, num_heads=12,
               intermediate_size=96, pos_conv_kernel=16, pos_conv_groups=4)


def gelu_tanh(x):
    return x * (0.5 * (1.0 + torch.tanh(math.sqrt(2.0 / math.pi) * (x + 0.044715 * torch.pow(x, 3)))))


class PosEnc(nn.Module):
    """Sinusoids of max_len rows, buffer `pe` (max_len, 1, H); forward adds pe[:x.size(0)] to a
    batch-first x: with batch 1 that is pe[0] on every frame."""

    def __init__(self, h):
        super().__init__()
        pos = torch.arange(PE_ROWS, dtype=torch.float32).unsqueeze(1)
        div = torch.exp(torch.arange(0, h, 2, dtype=torch.float32) * (-math.log(10000.0) / h))
        pe = torch.zeros(PE_ROWS, h)
        pe[:, 0::2] = torch.sin(pos * div)
        pe[:, 1::2] = torch.cos(pos * div)
        self.register_buffer("pe", pe.unsqueeze(1))
        self.drop = nn.Dropout(0.1)

    def forward(self, x):
        return self.drop(x + self.pe[:x.size(0)].transpose(0, 1))


class Attn(nn.Module):
    def __init__(self, h):
        super().__init__()
        self.to_qkv = nn.Linear(h, 3 * h, bias=False)
        self.to_out = nn.Linear(h, h)
        self.scale = h ** -0.5

    def forward(self, x):  # (B, n, H); the last axis splits as (qkv, heads, d)
        b, n, h = x.shape
        qkv = self.to_qkv(x).view(b, n, 3, VQ_HEADS, h // VQ_HEADS).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0], qkv[1], qkv[2]
        a = torch.softmax((q @ k.transpose(-1, -2)) * self.scale, dim=-1)
        return self.to_out((a @ v).transpose(1, 2).reshape(b, n, h))


class Mlp(nn.Module):
    def __init__(self, h, i):
        super().__init__()
        self.l1 = nn.Linear(h, i)
        self.l2 = nn.Linear(i, h)

    def forward(self, x):
        return self.l2(gelu_tanh(self.l1(x)))


class PreNorm(nn.Module):
    """x + fn(LayerNorm(x)); names `fn.norm.*`, `fn.fn.*` (Residual(Norm(fn)))."""

    def __init__(self, fn, h):
        super().__init__()
        self.fn = nn.Module()
        self.fn.norm = nn.LayerNorm(h, eps=1e-5)
        self.fn.fn = fn

    def forward(self, x):
        return x + self.fn.fn(self.fn.norm(x))


class VqTransformer(nn.Module):
    def __init__(self, h, i, layers):
        super().__init__()
        blocks = []
        for _ in range(layers):
            blocks += [PreNorm(Attn(h), h), PreNorm(Mlp(h, i), h)]
        self.net = nn.Sequential(*blocks)

    def forward(self, x):
        return self.net(x)


class Lin(nn.Module):
    def __init__(self, a, b):
        super().__init__()
        self.net = nn.Linear(a, b)

    def forward(self, x):
        return self.net(x)


def conv_block(h):
    return nn.Sequential(nn.Conv1d(h, h, 5, stride=1, padding=2, padding_mode="replicate"),
                         nn.LeakyReLU(NEG), nn.InstanceNorm1d(h, affine=False))


class VqEncoder(nn.Module):
    def __init__(self, v, h, i, layers):
        super().__init__()
        self.vertice_mapping = nn.Sequential(nn.Linear(v, h), nn.LeakyReLU(NEG))
        self.squasher = nn.Sequential(conv_block(h))
        self.encoder_transformer = VqTransformer(h, i, layers)
        self.encoder_pos_embedding = PosEnc(h)
        self.encoder_linear_embedding = Lin(h, h)

    def forward(self, x):  # (B, T, V) → (B, T, H)
        x = self.vertice_mapping(x)
        x = self.squasher(x.permute(0, 2, 1)).permute(0, 2, 1)
        return self.encoder_transformer(self.encoder_pos_embedding(self.encoder_linear_embedding(x)))


class VqDecoder(nn.Module):
    def __init__(self, v, h, i, layers):
        super().__init__()
        self.expander = nn.ModuleList([conv_block(h)])
        self.decoder_transformer = VqTransformer(h, i, layers)
        self.decoder_pos_embedding = PosEnc(h)
        self.decoder_linear_embedding = Lin(h, h)
        self.vertice_map_reverse = nn.Linear(h, v)

    def forward(self, x):  # (B, H, T) → (B, T, V)
        x = self.expander[0](x).permute(0, 2, 1)
        x = self.decoder_pos_embedding(self.decoder_linear_embedding(x))
        return self.vertice_map_reverse(self.decoder_transformer(x))


class Quantizer(nn.Module):
    def __init__(self, n, zd):
        super().__init__()
        self.embedding = nn.Embedding(n, zd)
        self.embedding.weight.data.uniform_(-1.0 / n, 1.0 / n)

    def forward(self, z):  # (B, N, zd) → z_q (B, zd, N), commitment loss, indices
        e = self.embedding.weight
        zf = z.reshape(-1, e.shape[1])
        d = (zf ** 2).sum(1, keepdim=True) + (e ** 2).sum(1) - 2 * zf @ e.t()
        idx = torch.argmin(d, dim=1)
        zq = e[idx].view(z.shape)
        loss = 0.25 * torch.mean((zq.detach() - z) ** 2) + torch.mean((zq - z.detach()) ** 2)
        zq = z + (zq - z).detach()
        return zq.permute(0, 2, 1).contiguous(), loss, idx


class VQAutoEncoder(nn.Module):
    def __init__(self, v, h=32, i=64, layers=2, fq=2, n_embed=256):
        super().__init__()
        assert h % fq == 0
        self.fq, self.zd = fq, h // fq
        self.encoder = VqEncoder(v, h, i, layers)
        self.decoder = VqDecoder(v, h, i, layers)
        self.quantize = Quantizer(n_embed, self.zd)

    def encode(self, x):
        h = self.encoder(x)
        return self.quantize(h.reshape(x.shape[0], -1, self.zd))

    def decode(self, q):  # (B, zd, T·fq) → (B, T, V)
        q = q.permute(0, 2, 1).reshape(q.shape[0], -1, self.fq * self.zd).permute(0, 2, 1).contiguous()
        return self.decoder(q)


class TinyCodeTalker(nn.Module):
    """Stage 2; `autoencoder` is set from outside (not saved in the stage-2 file)."""

    def __init__(self, v, subjects, fq_zd, d=32, layers=2):
        super().__init__()
        self.cfg = ri.check_config(dict(ENCODER, feature_dim=d, vertice_dim=v, num_identity_classes=subjects,
                                        decoder_heads=S2_HEADS))
        self.audio_encoder = ri.AudioEncoder(self.cfg)
        self.audio_feature_map = nn.Linear(self.cfg["hidden_size"], d)
        self.vertice_map = nn.Linear(v, d)
        self.PPE = tff.PPE(d)
        layer = nn.TransformerDecoderLayer(d_model=d, nhead=S2_HEADS, dim_feedforward=2 * d, dropout=0.1,
                                           batch_first=True)
        self.transformer_decoder = nn.TransformerDecoder(layer, num_layers=layers)
        self.feat_map = nn.Linear(d, fq_zd, bias=False)
        self.learnable_style_emb = nn.Embedding(subjects, d)
        nn.init.constant_(self.feat_map.weight, 0)


def encode_audio(model, audio, frames=None, feat_dropout=0.0):
    """Memory (1, T, D): CNN, interpolation to `frames` (training: the ground truth's count, as the
    official forward) or int(T50/50·30) (inference), projection, encoder, audio_feature_map."""
    x = torch.from_numpy(ri.normalise_audio(audio)).view(1, 1, -1)
    ae = model.audio_encoder
    cnn = ae.feature_extractor(x)
    t = frames if frames is not None else ri.motion_frames(cnn.shape[2], model.cfg)
    interp = F.interpolate(cnn, size=t, mode="linear", align_corners=True)
    mem = model.audio_feature_map(ae.encoder(ae.feature_projection(interp.transpose(1, 2))))
    return F.dropout(mem, feat_dropout, model.training) if feat_dropout > 0 else mem


def align_mask(n, s):
    m = torch.ones(n, s, dtype=torch.bool)
    k = min(n, s)
    m[torch.arange(k), torch.arange(k)] = False
    return m


def forward_teacher(model, vq, mem, off, style_idx, fed=None):
    """Teacher forcing: token 0 = the style (as in inference), token t = vertice_map(x_{t-1}) + style
    with x = the ground truth (the official forward) or `fed` (T-1 rows: what the autoregressive loop
    fed back, for scheduled sampling) → PPE → decoder → feat_map → quantise → VQ decode. Returns
    (pred offsets (T, V), feat_out (T·fq, zd))."""
    t = off.shape[0]
    style = model.learnable_style_emb(torch.tensor([style_idx])).unsqueeze(1)  # (1, 1, D)
    prev = off[:-1] if fed is None else fed[:t - 1]
    x = torch.cat([style, model.vertice_map(prev.unsqueeze(0)) + style], 1)
    x = x + model.PPE.pe[:, :t]
    y = model.transformer_decoder(x, mem, tgt_mask=tff.temporal_bias(t), memory_mask=align_mask(t, mem.shape[1]))
    feat = model.feat_map(y).reshape(1, t * vq.fq, vq.zd)
    q, _, _ = vq.quantize(feat)
    return vq.decode(q)[0], feat[0]


def predict_official(model, vq, audio, style_idx, mem=None, fed=None):
    """The official predict loop (docs/MODEL.md "What predict computes"), offsets (T, V). `fed`: a
    list that receives the rows fed back (decoded[-1] of each step but the last)."""
    with torch.no_grad():
        mem = encode_audio(model, audio) if mem is None else mem
        t = mem.shape[1]
        style = model.learnable_style_emb(torch.tensor([style_idx])).unsqueeze(1)
        emb = style
        for i in range(t):
            n = emb.shape[1]
            x = emb + model.PPE.pe[:, :n]
            y = model.transformer_decoder(x, mem, tgt_mask=tff.temporal_bias(n), memory_mask=align_mask(n, t))
            feat = model.feat_map(y).reshape(1, n * vq.fq, vq.zd)
            q, _, _ = vq.quantize(feat)
            if i == 0:
                dec = vq.decode(torch.cat([q, q], dim=-1))[:, :1]
            else:
                dec = vq.decode(q)
            if i != t - 1:
                if fed is not None:
                    fed.append(dec[0, -1])
                emb = torch.cat([emb, model.vertice_map(dec[:, -1]).unsqueeze(1) + style], 1)
        q, _, _ = vq.quantize(feat)
        return vq.decode(q)[0]


def load_pair(stage2):
    s2 = torch.load(stage2, map_location="cpu")["state_dict"]
    s1 = torch.load(stage2.replace("stage2", "stage1"), map_location="cpu")["state_dict"]
    V, H = s1["decoder.vertice_map_reverse.weight"].shape
    I = s1["decoder.decoder_transformer.net.1.fn.fn.l1.weight"].shape[0]
    layers = sum(1 for k in s1 if k.startswith("decoder.decoder_transformer.net.") and k.endswith("fn.fn.to_qkv.weight"))
    n, zd = s1["quantize.embedding.weight"].shape
    vq = VQAutoEncoder(V, H, I, layers, H // zd, n)
    vq.load_state_dict(s1, strict=True)
    D = s2["vertice_map.weight"].shape[0]
    L = sum(1 for k in s2 if k.endswith("self_attn.in_proj_weight"))
    m = TinyCodeTalker(V, s2["learnable_style_emb.weight"].shape[0], s2["feat_map.weight"].shape[0], D, L)
    m.load_state_dict(s2, strict=True)
    return m.eval(), vq.eval()


def cmd_predict(argv):
    ap = argparse.ArgumentParser(prog="train_tiny_codetalker.py predict")
    ap.add_argument("--model", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--split", default="test")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    m, vq = load_pair(a.model)
    templates = tc.read_templates(a.data)
    subjects = list(dict.fromkeys(s for s, _ in tc.split_ids(a.data, "train")[1]))
    os.makedirs(a.out, exist_ok=True)
    n = 0
    for subj, sid in tc.split_ids(a.data, a.split)[1]:
        x, sr = ri.read_wav(os.path.join(a.data, "wav", sid + ".wav"))
        if sr != 16000:
            raise SystemExit("%s: %d Hz; predict reads 16 kHz wavs (train_tiny_faceformer.py resample)" % (sid, sr))
        for c in ([subj] if subj in subjects else subjects):
            off = predict_official(m, vq, x, subjects.index(c)).numpy()
            out = off + templates[subj].reshape(1, -1).astype(np.float32)
            np.save(os.path.join(a.out, "%s_condition_%s.npy" % (sid, c)), out.astype(np.float32))
            n += 1
    print("wrote %d predictions to %s" % (n, a.out))


def cmd_fixture(argv):
    ap = argparse.ArgumentParser(prog="train_tiny_codetalker.py fixture")
    ap.add_argument("--model", required=True)
    ap.add_argument("--wav", required=True)
    ap.add_argument("--condition", type=int, default=2)
    ap.add_argument("--out-npy", required=True)
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    m, vq = load_pair(a.model)
    x, sr = ri.read_wav(a.wav)
    assert sr == 16000
    off = predict_official(m, vq, x, a.condition).numpy().astype(np.float32)
    np.save(a.out_npy, off)
    print("wrote %s %s" % (a.out_npy, off.shape))


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "predict":
        return cmd_predict(sys.argv[2:])
    if len(sys.argv) > 1 and sys.argv[1] == "fixture":
        return cmd_fixture(sys.argv[2:])
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True, help="the stage-2 file, …stage2.pth.tar (stage 1 beside it)")
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--epochs1", type=int, default=150)
    ap.add_argument("--epochs2", type=int, default=60)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--max-minutes", type=float, default=15.0)
    ap.add_argument("--w-vel", type=float, default=10.0)
    ap.add_argument("--w-lip", type=float, default=5.0)
    ap.add_argument("--w-reg", type=float, default=1.0)
    ap.add_argument("--w-style", type=float, default=1.0)
    ap.add_argument("--val-every", type=int, default=5)
    ap.add_argument("--aug-speed", default="0.9,0.95,1.05,1.1")
    ap.add_argument("--aug-prob", type=float, default=0.5)
    ap.add_argument("--feat-dropout", type=float, default=0.1)
    ap.add_argument("--ar-prob", type=float, default=0.5,
                    help="scheduled sampling: the probability that a stage-2 step feeds the decoder what the "
                         "autoregressive loop (run without gradient) fed back instead of the ground truth")
    ap.add_argument("--hidden", type=int, default=32, help="VQ-VAE hidden_size (= face_quan_num·zquant_dim)")
    ap.add_argument("--face-quan-num", type=int, default=2)
    ap.add_argument("--n-embed", type=int, default=256)
    ap.add_argument("--vq-layers", type=int, default=2)
    ap.add_argument("--feature-dim", type=int, default=32)
    ap.add_argument("--s2-layers", type=int, default=2)
    a = ap.parse_args()
    assert "stage2" in os.path.basename(a.out), "--out must name the stage-2 file (…stage2…)"
    out1 = os.path.join(os.path.dirname(a.out), os.path.basename(a.out).replace("stage2", "stage1"))
    rng = tc.start(a, print_seed=False)

    templates = tc.read_templates(a.data)
    lips, lip_cols, pair = tc.read_lips(a.data)
    train = tc.split_ids(a.data, "train")[1]
    subjects = list(dict.fromkeys(s for s, _ in train))
    V3 = next(iter(templates.values())).size
    speeds = [float(v) for v in a.aug_speed.split(",") if v.strip()]
    seqs = []
    for subj, sid in train:
        tpl = templates[subj].reshape(1, -1).astype(np.float32)
        gt60 = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)
        variants = [(tc.load_audio(a.data, sid), torch.from_numpy((gt60[::2] - tpl) * 1000.0))]
        for r in speeds:
            variants.append((tc.load_audio(a.data, sid, r), torch.from_numpy((tc.speed_targets(gt60, r) - tpl) * 1000.0)))
        seqs.append((sid, subjects.index(subj), variants))
    vals = []
    for subj, sid in tc.split_ids(a.data, "val")[1]:
        tpl = templates[subj].reshape(1, -1).astype(np.float32)
        gt = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)[::2]
        vals.append((sid, tc.load_audio(a.data, sid), torch.from_numpy((gt - tpl) * 1000.0), tpl * 1000.0))
    print("train sequences: %d (%s); val sequences: %d" % (len(seqs), ", ".join(subjects), len(vals)))

    def sched_for(opt, total):
        return torch.optim.lr_scheduler.LambdaLR(
            opt, lambda s: min(1.0, (s + 1) / 50) * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, s / total)))))

    # ---------------- stage 1: the VQ-VAE on the training offsets (all speed variants) -------------
    t0 = time.time()
    vq = VQAutoEncoder(V3, a.hidden, 2 * a.hidden, a.vq_layers, a.face_quan_num, a.n_embed)
    opt = torch.optim.Adam(vq.parameters(), lr=a.lr)
    sched = sched_for(opt, a.epochs1 * len(seqs))
    best1 = None
    for ep in range(a.epochs1):
        vq.train()
        acc = np.zeros(3)
        for j in rng.permutation(len(seqs)):
            variants = seqs[j][2]
            off = variants[int(rng.integers(len(variants)))][1] if speeds else variants[0][1]
            q, qloss, _ = vq.encode(off.unsqueeze(0))
            rec = vq.decode(q)[0]
            l_rec = F.l1_loss(rec, off)
            l_lip = F.l1_loss(rec[:, lip_cols], off[:, lip_cols])
            loss = l_rec + qloss + l_lip
            tc.train_step(vq.parameters(), opt, sched, loss)
            acc += [loss.item(), l_rec.item(), qloss.item()]
        acc /= len(seqs)
        if (ep + 1) % a.val_every == 0 or ep + 1 == a.epochs1:
            vq.eval()
            with torch.no_grad():
                lm = []
                for sid, audio, off, tpl in vals:
                    q, _, idx = vq.encode(off.unsqueeze(0))
                    e = (vq.decode(q)[0] - off).view(off.shape[0], -1, 3)[:, torch.from_numpy(lips)]
                    lm.append(e.norm(dim=2).max(1).values.mean().item())
                used = len(set(idx.tolist()))
            v = float(np.mean(lm))
            print("stage 1 epoch %3d  loss %.4f  L1 %.4f  quant %.4f mm  val lip_max (reconstruction) %.4f mm  "
                  "codes used (last val seq) %d  (%.0f s)" % (ep + 1, *acc, v, used, time.time() - t0), flush=True)
            if best1 is None or v < best1[0]:
                best1 = (v, ep + 1, {k: t.detach().clone() for k, t in vq.state_dict().items()})
    vq.load_state_dict(best1[2])
    vq.eval()
    for p in vq.parameters():
        p.requires_grad_(False)
    t1 = time.time() - t0
    print("stage 1: selected epoch %d (val reconstruction lip_max %.4f mm), %.1f s" % (best1[1], best1[0], t1))

    # ---------------- stage 2: audio → codes, teacher forcing, the VQ-VAE frozen -------------------
    model = TinyCodeTalker(V3, len(subjects), a.hidden, a.feature_dim, a.s2_layers)
    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    sched = sched_for(opt, a.epochs2 * len(seqs))
    codes = []
    with torch.no_grad():
        for sid, si, variants in seqs:
            codes.append([vq.encode(o.unsqueeze(0))[0][0].t().contiguous() for _, o in variants])  # (T·fq, zd)

    def val_score():
        model.eval()
        lm, ls = [], []
        for sid, audio, off, tpl in vals:
            for c in range(len(subjects)):
                tc.val_lips(predict_official(model, vq, audio, c), off, tpl, lips, pair, lm, ls)
        return tc.val_total(lm, ls)

    t0 = time.time()
    best2 = None
    for ep in range(a.epochs2):
        model.train()
        acc = np.zeros(4)
        for j in rng.permutation(len(seqs)):
            sid, si, variants = seqs[j]
            k = 1 + int(rng.integers(len(speeds))) if speeds and rng.random() < a.aug_prob else 0
            audio, off = variants[k]
            fed = None
            if a.ar_prob > 0 and rng.random() < a.ar_prob:  # scheduled sampling: the loop's own inputs
                model.eval()
                rows = []
                predict_official(model, vq, None, si, encode_audio(model, audio, off.shape[0]).detach(), rows)
                model.train()
                fed = torch.stack(rows) if rows else off[:0]
            mem = encode_audio(model, audio, off.shape[0], a.feat_dropout)
            pred, feat = forward_teacher(model, vq, mem, off, si, fed)
            l_mse = F.mse_loss(pred, off)
            l_reg = F.mse_loss(feat, codes[j][k])
            l_vel = F.mse_loss(pred[1:] - pred[:-1], off[1:] - off[:-1])
            l_lip = F.mse_loss(pred[:, lip_cols], off[:, lip_cols])
            loss = l_mse + a.w_reg * l_reg + a.w_vel * l_vel + a.w_lip * l_lip
            if a.w_style > 0:
                loss = loss + a.w_style * tc.style_spread(model.learnable_style_emb.weight, 0)
            tc.train_step(model.parameters(), opt, sched, loss)
            acc += [loss.item(), l_mse.item(), l_reg.item(), l_lip.item()]
        acc /= len(seqs)
        el = time.time() - t0
        print("stage 2 epoch %3d  loss %.4f  mse %.4f  reg %.4f  lip %.4f  (mm², %.0f s)" % (ep + 1, *acc, el), flush=True)
        if (ep + 1) % a.val_every == 0 or ep + 1 == a.epochs2:
            vs = val_score()
            print("  val lip_max+lip_sync %.4f  lip_max %.4f  lip_sync %.4f mm (autoregressive, 4 conditions)" % vs,
                  flush=True)
            if best2 is None or vs[0] < best2[0]:
                best2 = (vs[0], ep + 1, {k: t.detach().clone() for k, t in model.state_dict().items()}, vs)
        if el > a.max_minutes * 60 * (ep + 2) / (ep + 1):
            print("time budget reached after %d epochs" % (ep + 1))
            break
    t2 = time.time() - t0
    model.load_state_dict(best2[2])
    model.eval()
    print("stage 2: selected epoch %d (val lip_max+lip_sync %.4f, lip_max %.4f, lip_sync %.4f mm), %.1f s"
          % (best2[1], *best2[3], t2))

    with torch.no_grad():  # mm → m, the same functions
        vq.encoder.vertice_mapping[0].weight.mul_(1e3)
        vq.decoder.vertice_map_reverse.weight.mul_(1e-3)
        vq.decoder.vertice_map_reverse.bias.mul_(1e-3)
        model.vertice_map.weight.mul_(1e3)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    torch.save({"state_dict": {k: v.detach().clone().contiguous() for k, v in vq.state_dict().items()}}, out1)
    torch.save({"state_dict": {k: v.detach().clone().contiguous() for k, v in model.state_dict().items()}}, a.out)
    print("wrote %s (%.2f MB) and %s (%.2f MB); training %.1f s + %.1f s"
          % (out1, os.path.getsize(out1) / 1e6, a.out, os.path.getsize(a.out) / 1e6, t1, t2))
    print("summary:", json.dumps({"seed": a.seed, "stage1_selected_epoch": best1[1], "stage1_val_lip_max": best1[0],
                                  "stage2_selected_epoch": best2[1], "stage2_val": best2[3],
                                  "stage1_seconds": round(t1, 1), "stage2_seconds": round(t2, 1),
                                  "train_subjects": subjects}))


if __name__ == "__main__":
    main()
