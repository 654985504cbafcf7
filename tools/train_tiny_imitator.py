#!/usr/bin/env python3
"""Trains a small Imitator (same architecture as docs/MODEL.md, narrow layers) on a FaceFormer-layout
dataset's train split (the synthetic `mini` set), CPU only, and exports it as a lipbench model file.

    lipbench synth --preset mini --out RAW && lipbench preprocess vocaset --raw RAW --out DATA
    train_tiny_imitator.py --data DATA --out tools/models/imitator_tiny.safetensors \
        [--seed 7] [--epochs 30] [--threads 1] [--max-minutes 12] [--pred-dir DIR --pred-split test]
        [--w-style W] [--val-every N] [--aug-speed 0.9,0.95,1.05,1.1 --aug-prob P] [--feat-dropout P]
    (the committed model's command: tools/models/README.md)

- Training is autoregressive (as the released generalized training, train_teacher_forcing False):
  the decoder consumes its own outputs; a differentiable key/value-cached decoder (equal to the
  naive loop, checked before training) makes it affordable.
- Loss (seed, generalized training): MSE + 10·velocity MSE + 5·lip-vertex MSE, ground truth
  vertices_npy[::2] (60 → 30 fps) truncated to the prediction's length (both cut to the shorter),
  + --w-style × the spread of the style vectors (an unseen speaker is run with one training
  subject's style: condition 2 by default; a small spread keeps that style close to the average).
  Losses are printed in mm² (offsets are computed internally in mm; at export the 1e-3 is folded
  into the last hidden layer of the motion decoder (--basis-scale), so the exported model predicts
  meters and its basis keeps the trained weights' scale).
- Regularisation (training only, the exported architecture is unchanged): speed perturbation
  (--aug-speed: the audio resampled so it plays r times faster, the targets interpolated to the new
  timing) and dropout on the audio features (--feat-dropout).
- Model selection (--val-every): the val split (an unseen subject, run with --pred-condition) is
  scored every N epochs (lip_max + lip_sync, as lipbench eval computes them); the best state is
  exported. The val subject is never trained on.
- Condition one-hot = the subject's index in splits.json's train-subject list.
- Audio: the wav resampled to 16 kHz (reference_imitator.resample), normalised per utterance.
- With --pred-dir the exported model is reloaded and the split's predictions are written with the
  reference's naive loop as <subject>_<sentence>.npy (T30, V·3 float32) for `lipbench eval`.
"""
import argparse
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import reference_imitator as ri  # noqa: E402
import train_common as tc  # noqa: E402

MINI = dict(ri.FULL, conv_dim=[64] * 7, hidden_size=64, num_layers=2, num_heads=4,
            intermediate_size=128, pos_conv_kernel=16, pos_conv_groups=4, feature_dim=64,
            decoder_heads=4, decoder_ffn=128, decoder_layers=1)


encode = tc.encode  # the differentiable audio encoder → memory (1, T30, F)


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
    ap.add_argument("--w-style", type=float, default=0.0,
                    help="penalty on the spread of the style vectors (obj_vector columns minus their mean, "
                         "squared norm, mean over classes): an unseen speaker is run with one training "
                         "subject's style, so the subject-specific part is kept small")
    ap.add_argument("--val-every", type=int, default=0,
                    help="every N epochs score the val split (unseen subject, --pred-condition) and keep "
                         "the best state (model selection only; 0 = the last epoch)")
    ap.add_argument("--val-metric", choices=["lip_max+lip_sync", "lip_max"], default="lip_max+lip_sync",
                    help="what --val-every selects on (mm, lower is better)")
    ap.add_argument("--basis-scale", type=float, default=1e-3,
                    help="export reparametrisation c (the same function, LeakyReLU is positively "
                         "homogeneous): the last hidden layer ×c, final_out_layer weight ×1e-3/c. The "
                         "default 1e-3 folds the mm → m factor into the hidden layer, so the basis keeps "
                         "the trained mm-scale weights and Adam's fixed step (adapt lr 1e-4) is small "
                         "relative to them; 1 = the old export (basis weights ~4e-6, step ≫ weight)")
    ap.add_argument("--aug-speed", default="",
                    help="speed perturbation: comma-separated factors (e.g. 0.9,0.95,1.05,1.1); each step "
                         "uses one of them with probability --aug-prob (audio resampled, targets "
                         "interpolated to the new timing)")
    ap.add_argument("--aug-prob", type=float, default=0.5)
    ap.add_argument("--feat-dropout", type=float, default=0.0,
                    help="training-only dropout on the audio features (decoder memory)")
    ap.add_argument("--pred-dir")
    ap.add_argument("--pred-split", default="test")
    ap.add_argument("--pred-condition", type=int, default=2)
    a = ap.parse_args()
    rng = tc.start(a)

    templates = tc.read_templates(a.data)
    lips, lip_cols, pair = tc.read_lips(a.data)
    subjects, train = tc.split_ids(a.data, "train")
    V = next(iter(templates.values())).shape[0]
    cfg = ri.check_config(dict(MINI, num_identity_classes=len(subjects), vertice_dim=V * 3))
    print("config:", json.dumps(cfg))

    speeds = [float(v) for v in a.aug_speed.split(",") if v.strip()]
    seqs = []
    for subj, sid in train:
        audio = tc.load_audio(a.data, sid)
        gt = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)[::2]
        off = (gt - templates[subj].reshape(1, -1).astype(np.float32)) * 1000.0  # mm
        oh = torch.zeros(1, len(subjects))
        oh[0, subjects.index(subj)] = 1.0
        variants = [(audio, torch.from_numpy(off))]
        gt60 = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)
        for r in speeds:
            o = (tc.speed_targets(gt60, r) - templates[subj].reshape(1, -1).astype(np.float32)) * 1000.0
            variants.append((tc.load_audio(a.data, sid, r), torch.from_numpy(o)))
        seqs.append((sid, audio, torch.from_numpy(off), oh, variants))
    print("train sequences: %d (%s)" % (len(seqs), ", ".join(subjects)))
    vals = []
    if a.val_every > 0:
        _, val_ids = tc.split_ids(a.data, "val")
        for subj, sid in val_ids:
            gt = np.load(os.path.join(a.data, "vertices_npy", sid + ".npy")).astype(np.float32)[::2]
            off = (gt - templates[subj].reshape(1, -1).astype(np.float32)) * 1000.0
            vals.append((sid, tc.load_audio(a.data, sid), torch.from_numpy(off)))
        val_subj = val_ids[0][0]
        print("val sequences: %d (condition %d, model selection only)" % (len(vals), a.pred_condition))
    val_oh = torch.zeros(1, len(subjects))
    val_oh[0, a.pred_condition] = 1.0


    def val_score():
        """(lip_max + lip_sync, lip_max, lip_sync) of the val split in mm (templates cancel in the lip
        distance: offsets are compared), means over sequences."""
        lm, ls = [], []
        with torch.no_grad():
            for sid, audio, off in vals:
                pred = predict_mm(model, encode(model, audio), val_oh)
                n = min(pred.shape[0], off.shape[0])
                e = (pred[:n] - off[:n]).view(n, -1, 3)[:, torch.from_numpy(lips)]
                lm.append(e.norm(dim=2).max(1).values.mean().item())
                tpl = torch.from_numpy(templates[val_subj].reshape(-1, 3).astype(np.float32) * 1000.0)
                ls.append(tc.lip_sync(pair, (off.view(off.shape[0], -1, 3) + tpl).numpy(),
                                   (pred.view(pred.shape[0], -1, 3) + tpl).numpy()) if pair else 0.0)
        return float(np.mean(lm) + np.mean(ls)), float(np.mean(lm)), float(np.mean(ls))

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

    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    total_steps = a.epochs * len(seqs)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: min(1.0, (s + 1) / 50) * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(1.0, s / total_steps)))))
    t0 = time.time()
    hist = []
    best = None
    for ep in range(a.epochs):
        order = rng.permutation(len(seqs))
        acc = np.zeros(4)
        for j in order:
            sid, audio, off, oh, variants = seqs[j]
            if speeds and rng.random() < a.aug_prob:
                audio, off = variants[1 + int(rng.integers(len(speeds)))]
            pred = predict_mm(model, encode(model, audio, a.feat_dropout), oh)
            acc += tc.motion_step(pred, off, lip_cols, a, model.obj_vector.weight, 1, model.parameters(), opt, sched)
        acc /= len(seqs)
        hist.append(acc.tolist())
        el = time.time() - t0
        print("epoch %3d  loss %.4f  mse %.4f  vel %.5f  lip %.4f  (mm², %.0f s)" % (ep + 1, *acc, el),
              flush=True)
        if vals and ((ep + 1) % a.val_every == 0 or ep + 1 == a.epochs):
            vs = val_score()
            print("  val lip_max+lip_sync %.4f  lip_max %.4f  lip_sync %.4f mm" % vs, flush=True)
            score = vs[0] if a.val_metric == "lip_max+lip_sync" else vs[1]
            if best is None or score < best[0]:
                best = (score, ep + 1, {k: v.detach().clone() for k, v in model.state_dict().items()})
        if el > a.max_minutes * 60 * (ep + 2) / (ep + 1):  # next epoch would exceed the budget
            print("time budget reached after %d epochs" % (ep + 1))
            break
    train_s = time.time() - t0

    if best is not None:
        model.load_state_dict(best[2])
        print("selected epoch %d (val %s %.4f mm)" % (best[1], a.val_metric, best[0]))
    model.eval()
    with torch.no_grad():
        d6 = model.vertice_map_r.decoder[6]  # LeakyReLU is positively homogeneous: same function
        d6.weight.mul_(a.basis_scale)
        d6.bias.mul_(a.basis_scale)
        model.vertice_map_r.final_out_layer.weight.mul_(1e-3 / a.basis_scale)  # mm → m
        model.vertice_map_r.final_out_layer.bias.mul_(1e-3)
    os.makedirs(os.path.dirname(os.path.abspath(a.out)), exist_ok=True)
    # metadata as ri.save_model writes it, but without the "first_token" key when it is "zeros" (the
    # loader's default; the committed model has never carried it, tests/cli/provenance_test.cpp)
    meta_cfg = {k: v for k, v in cfg.items() if not (k == "first_token" and v == "zeros")}
    # the one-hot order (splits.json's train subjects), for `lipbench run --condition NAME`
    meta_cfg["train_subjects"] = list(subjects)
    ri.write_safetensors(a.out, ri.model_tensors(model, False),
                         {"format": ri.FORMAT, "config": json.dumps(meta_cfg)})
    print("wrote %s (%.2f MB), training %.1f s, final epoch loss %.4f mse %.4f vel %.5f lip %.4f mm²"
          % (a.out, os.path.getsize(a.out) / 1e6, train_s, *hist[-1]))
    summary = {"seed": a.seed, "epochs": len(hist), "selected_epoch": best[1] if best else len(hist), "train_seconds": round(train_s, 1),
               "final": dict(zip(["loss", "mse", "vel", "lip"], hist[-1])), "config": cfg,
               "train_subjects": subjects}
    print("summary:", json.dumps(summary))

    if a.pred_dir:
        m = ri.load_model(a.out)
        _, ids = tc.split_ids(a.data, a.pred_split)
        os.makedirs(a.pred_dir, exist_ok=True)
        for subj, sid in ids:
            res = ri.forward(m, tc.load_audio(a.data, sid), a.pred_condition, templates[subj], trace=False)
            np.save(os.path.join(a.pred_dir, sid + ".npy"), res["vertices"].astype(np.float32))
        print("wrote %d predictions of split %s (condition %d) to %s"
              % (len(ids), a.pred_split, a.pred_condition, a.pred_dir))


if __name__ == "__main__":
    main()
