"""What the tiny-model training scripts share (tools/train_tiny_imitator.py, train_tiny_faceformer.py,
train_tiny_codetalker.py; their models: tools/models/README.md): the run's start (header, seeds), the
data set's templates, lips and split, the audio and its speed perturbation, lipbench's lip_sync for model selection, the motion losses, the style
spread and one optimiser step. Moving them here changed no operation: the three scripts still
write their committed checkpoints byte for byte (tools/models/README.md).
"""
import json
import os
import pickle
import sys

import numpy as np
import torch
import torch.nn.functional as F

import reference_imitator as ri


def start(a, print_seed=True):
    """The run's header (the command line, the seed) and its seeding: torch's threads and seed, and
    the numpy generator of the epoch order and the augmentation draws, returned."""
    print("command:", " ".join([os.path.basename(sys.argv[0])] + sys.argv[1:]))
    if print_seed:
        print("seed:", a.seed)
    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    return np.random.default_rng(a.seed)


def read_templates(data):
    """templates.pkl (a Python 2 pickle): {subject: (V, 3) template}."""
    with open(os.path.join(data, "templates.pkl"), "rb") as fh:
        return pickle.load(fh, encoding="latin1")


def read_lips(data):
    """regions.json's lip vertices, their V·3 offset columns, and its lip pair (or None)."""
    with open(os.path.join(data, "regions.json")) as fh:
        regions = json.load(fh)
    lips = np.asarray(regions["regions"]["lips"], np.int64)
    cols = torch.from_numpy(np.stack([lips * 3, lips * 3 + 1, lips * 3 + 2], 1).reshape(-1))
    return lips, cols, regions.get("lip_pair")


def split_ids(data, split):
    """(the split's subjects, [(subject, sequence id)...] of its sentences that have a wav)."""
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


def load_audio(data, seq_id, speed=1.0):
    """16 kHz audio; speed r ≠ 1 plays the recording r times faster (pitch shifts with it)."""
    x, sr = ri.read_wav(os.path.join(data, "wav", seq_id + ".wav"))
    return ri.resample(x, sr * speed, 16000)


def speed_targets(gt60, speed):
    """Offsets at 30 fps for audio played `speed` times faster: frame k ↔ 60 fps index 2·k·speed,
    linear interpolation (speed 1 = gt60[::2])."""
    n = int((gt60.shape[0] - 1) / (2.0 * speed)) + 1
    t = np.arange(n) * 2.0 * speed
    i0 = np.minimum(np.floor(t).astype(np.int64), gt60.shape[0] - 1)
    i1 = np.minimum(i0 + 1, gt60.shape[0] - 1)
    w = (t - i0)[:, None].astype(np.float32)
    return gt60[i0] * (1 - w) + gt60[i1] * w


def lip_sync(pair, g, p):
    """lipbench eval's lip_sync (docs/METRICS.md): DTW-L1 of the lip-distance curves / T_G."""
    dg = np.linalg.norm(g[:, pair["upper"]] - g[:, pair["lower"]], axis=1)
    dp = np.linalg.norm(p[:, pair["upper"]] - p[:, pair["lower"]], axis=1)
    D = np.full((len(dg) + 1, len(dp) + 1), np.inf)
    D[0, 0] = 0.0
    for i in range(1, len(dg) + 1):
        c = np.abs(dg[i - 1] - dp)
        row, prev = D[i], D[i - 1]
        for j in range(1, len(dp) + 1):
            row[j] = c[j - 1] + min(prev[j - 1], prev[j], row[j - 1])
    return D[-1, -1] / len(dg)


def encode(model, audio, feat_dropout=0.0):
    """Imitator's and the tiny FaceFormer's differentiable audio encoder → memory (1, T30, F): CNN,
    linear interpolation 50 → 30 fps (int(T50/50·30) frames), projection, encoder,
    audio_feature_map; feat_dropout: training-only dropout on it."""
    x = torch.from_numpy(ri.normalise_audio(audio)).view(1, 1, -1)
    ae = model.audio_encoder
    cnn = ae.feature_extractor(x)
    t30 = ri.motion_frames(cnn.shape[2], model.cfg)
    interp = F.interpolate(cnn, size=t30, mode="linear", align_corners=True)
    enc = ae.encoder(ae.feature_projection(interp.transpose(1, 2)))
    mem = model.audio_feature_map(enc)
    return F.dropout(mem, feat_dropout) if feat_dropout > 0 else mem


def val_lips(pred, off, tpl, lips, pair, lm, ls):
    """A validation prediction's lip_max (mm, over the common frames) appended to lm and, with a
    lip pair, its lip_sync on offsets + template (numpy) to ls."""
    n = min(pred.shape[0], off.shape[0])
    e = (pred[:n] - off[:n]).view(n, -1, 3)[:, torch.from_numpy(lips)]
    lm.append(e.norm(dim=2).max(1).values.mean().item())
    if pair:
        ls.append(lip_sync(pair, (off.numpy() + tpl).reshape(off.shape[0], -1, 3),
                           (pred.numpy() + tpl).reshape(pred.shape[0], -1, 3)))


def val_total(lm, ls):
    """(lip_max + lip_sync, lip_max, lip_sync): the means of val_lips' lists (lip_sync 0 without a pair)."""
    lm, ls = float(np.mean(lm)), float(np.mean(ls)) if ls else 0.0
    return lm + ls, lm, ls


def motion_losses(p, y, lip_cols):
    """MSE, velocity MSE and lip-vertex MSE of predicted offsets p against targets y (T, V·3)."""
    return (F.mse_loss(p, y), F.mse_loss(p[1:] - p[:-1], y[1:] - y[:-1]), F.mse_loss(p[:, lip_cols], y[:, lip_cols]))


def style_spread(W, dim):
    """Mean over the style vectors of ‖vector − their mean‖²; `dim` is the axis that indexes the
    vectors (1: Imitator's obj_vector weight, one column per subject; 0: one row per subject)."""
    return ((W - W.mean(dim, keepdim=True)) ** 2).sum(1 - dim).mean()


def motion_step(pred, off, lip_cols, a, style_W, style_dim, params, opt, sched):
    """One sequence's step of the offset-regression models (Imitator, FaceFormer): the motion losses
    on the common frames, weighted by a.w_vel and a.w_lip, plus a.w_style × the style spread of
    style_W, then train_step. Returns [loss, mse, vel, lip]."""
    n = min(pred.shape[0], off.shape[0])
    p, y = pred[:n], off[:n]
    l_mse, l_vel, l_lip = motion_losses(p, y, lip_cols)
    loss = l_mse + a.w_vel * l_vel + a.w_lip * l_lip
    if a.w_style > 0:
        loss = loss + a.w_style * style_spread(style_W, style_dim)
    train_step(params, opt, sched, loss)
    return [loss.item(), l_mse.item(), l_vel.item(), l_lip.item()]


def train_step(params, opt, sched, loss):
    """Backward, the gradient norm clipped to 1, one optimiser and one schedule step."""
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(params, 1.0)
    opt.step()
    sched.step()
