"""What the tiny-model training scripts share (tools/train_tiny_imitator.py, train_tiny_faceformer.py,
train_tiny_codetalker.py; their models: tools/models/README.md): the split's sequences, the audio
and its speed perturbation, lipbench's lip_sync for model selection, the motion losses, the style
spread and one optimiser step. Moving them here changed no operation: the three scripts still
write their committed checkpoints byte for byte (tools/models/README.md).
"""
import json
import os

import numpy as np
import torch
import torch.nn.functional as F

import reference_imitator as ri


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


def motion_losses(p, y, lip_cols):
    """MSE, velocity MSE and lip-vertex MSE of predicted offsets p against targets y (T, V·3)."""
    return (F.mse_loss(p, y), F.mse_loss(p[1:] - p[:-1], y[1:] - y[:-1]), F.mse_loss(p[:, lip_cols], y[:, lip_cols]))


def style_spread(W, dim):
    """Mean over the style vectors of ‖vector − their mean‖²; `dim` is the axis that indexes the
    vectors (1: Imitator's obj_vector weight, one column per subject; 0: one row per subject)."""
    return ((W - W.mean(dim, keepdim=True)) ** 2).sum(1 - dim).mean()


def train_step(params, opt, sched, loss):
    """Backward, the gradient norm clipped to 1, one optimiser and one schedule step."""
    opt.zero_grad()
    loss.backward()
    torch.nn.utils.clip_grad_norm_(params, 1.0)
    opt.step()
    sched.step()
