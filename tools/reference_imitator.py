#!/usr/bin/env python3
"""Independent PyTorch reference of the Imitator network (docs/MODEL.md), for parity tests.

Written from docs/MODEL.md with PyTorch's own building blocks: nn.Conv1d, nn.GroupNorm(C, C),
exact GELU, F.interpolate(mode="linear", align_corners=True), nn.LayerNorm,
torch.nn.utils.weight_norm(conv, dim=2), nn.TransformerDecoderLayer (batch_first, post-LN, ReLU,
dropout 0; train mode with given masks through DropoutReplay) and the released code's NAIVE autoregressive loop: at step t the decoder re-runs over the
whole prefix of t+1 tokens, with a causal tgt_mask (-inf above the diagonal) and a (t+1)×T30
memory_mask that is -inf everywhere but [j, j]. State-dict names are the official ones (the released
checkpoint's names without the `nn_model.` prefix), so `model.state_dict()` is what a lipbench model
file holds.

A second, independent implementation of the viseme decoder (numpy float64 with a key/value cache,
`decode_cached_numpy`) checks the naive loop (`self_check`).

Library use:
    import reference_imitator as ri
    cfg = ri.preset("tiny"); model = ri.build_model(cfg, seed=0)
    out = ri.forward(model, audio_f32_16k, condition=2, template=tmpl_v3)   # dict of numpy arrays
    ri.save_model(model, "m.safetensors")          # official names, F32, lipbench metadata
    model = ri.load_model("m.safetensors")

CLI:
    reference_imitator.py random --preset tiny|full --seed 0 --out M.safetensors [--vertice-dim N]
                                 [--first-token zeros|style]
    reference_imitator.py run --model M --audio A.wav|A.npy --template T.npy --condition 2 --out P.npy
                              [--threads N] [--trace DIR] [--time] [--first-token zeros|style]

Config key "first_token" (safetensors metadata config; absent = "zeros"): "zeros" = the official
code since its style-leak fix, token 0 of the viseme decoder is zeros at every step; "style" = the
code the released checkpoint was trained with, token 0 is zeros
at step 0 and obj_vector(one_hot) (+ the positional term) from step 1 on, so the final viseme row 0
comes from the style token (unless T30 = 1). forward(..., first_token=None) follows the config.
    reference_imitator.py check        # naive loop vs KV-cache decoder, T50/T30 arithmetic
    reference_imitator.py features --model M --audio A.npy --condition C --out F.npy
                              [--frames N] [--dropout P --keep FLAGS.u8]
        viseme features with the official style_forward's options: --frames = output_len (the
        CNN features interpolated to exactly N frames, N decoder steps); --dropout with the keep
        flags lipbench drew (runner Trace::dropout_keep, one byte each) replays exactly those masks
        in the train-mode decoder (DropoutReplay).
"""
import argparse
import copy
import json
import math
import os
import struct
import sys
import time
import wave

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

FORMAT = "lipbench-imitator-v1"

# The full-size configuration = the defaults of runner/config.hpp.
FULL = {
    "conv_dim": [512] * 7,
    "conv_kernel": [10, 3, 3, 3, 3, 2, 2],
    "conv_stride": [5, 2, 2, 2, 2, 2, 2],
    "hidden_size": 768,
    "num_layers": 12,
    "num_heads": 12,
    "intermediate_size": 3072,
    "pos_conv_kernel": 128,
    "pos_conv_groups": 16,
    "feature_dim": 64,
    "decoder_heads": 4,
    "decoder_ffn": 128,
    "decoder_layers": 1,
    "num_identity_classes": 8,
    "vertice_dim": 15069,
    "leaky_slope": 0.01,
    "input_fps": 50.0,
    "output_fps": 30.0,
    "positional_encoding": "imitator-constant",
    # Token 0 of the viseme decoder: "zeros" (zeros at every step) or "style" (zeros at step 0,
    # obj_vector(one_hot) from step 1 on: the released checkpoint's code; docs/MODEL.md). Absent = "zeros".
    "first_token": "zeros",
}

FIRST_TOKEN_MODES = ("zeros", "style")

TINY = dict(FULL, conv_dim=[32] * 7, hidden_size=32, num_layers=2, num_heads=4,
            intermediate_size=64, pos_conv_kernel=8, pos_conv_groups=4, feature_dim=16,
            decoder_heads=4, decoder_ffn=32, decoder_layers=1, num_identity_classes=8,
            vertice_dim=150)

# Narrow but not tiny: the real decoder width (64) and wider encoder, still fast.
WIDE = dict(FULL, conv_dim=[64] * 7, hidden_size=96, num_layers=3, num_heads=4,
            intermediate_size=192, pos_conv_kernel=16, pos_conv_groups=8, feature_dim=64,
            decoder_heads=4, decoder_ffn=128, decoder_layers=1, num_identity_classes=8,
            vertice_dim=600)

PRESETS = {"full": FULL, "tiny": TINY, "wide": WIDE}

CONFIG_KEYS = list(FULL)


def preset(name, **overrides):
    cfg = copy.deepcopy(PRESETS[name])
    cfg.update(overrides)
    return check_config(cfg)


def check_config(cfg):
    cfg = dict(cfg)
    for k in CONFIG_KEYS:
        if k not in cfg:
            cfg[k] = copy.deepcopy(FULL[k])
    if isinstance(cfg["conv_dim"], int):
        cfg["conv_dim"] = [cfg["conv_dim"]] * len(cfg["conv_kernel"])
    n = len(cfg["conv_kernel"])
    if not (len(cfg["conv_dim"]) == n == len(cfg["conv_stride"]) and n > 0):
        raise ValueError("config: conv_dim, conv_kernel, conv_stride must have the same length")
    if cfg["hidden_size"] % cfg["num_heads"]:
        raise ValueError("config: hidden_size not divisible by num_heads")
    if cfg["feature_dim"] % cfg["decoder_heads"]:
        raise ValueError("config: feature_dim not divisible by decoder_heads")
    if cfg["hidden_size"] % cfg["pos_conv_groups"]:
        raise ValueError("config: hidden_size not divisible by pos_conv_groups")
    if cfg["positional_encoding"] not in ("imitator-constant", "sinusoidal"):
        raise ValueError("config: positional_encoding must be imitator-constant or sinusoidal")
    if cfg["first_token"] not in FIRST_TOKEN_MODES:
        raise ValueError("config: first_token must be zeros or style")
    return cfg


# ----------------------------------------------------------------------------------------------
# Lengths
def cnn_frames(n_samples, cfg):
    t = n_samples
    for k, s in zip(cfg["conv_kernel"], cfg["conv_stride"]):
        if t < k:
            return 0
        t = (t - k) // s + 1
    return t


def motion_frames(t50, cfg):
    """int(T50 / input_fps * output_fps) in double precision, truncated (205 → 122)."""
    return int(t50 / float(cfg["input_fps"]) * float(cfg["output_fps"]))


def normalise_audio(audio):
    """(x − mean) / sqrt(var + 1e-7), population variance; statistics in float64, result float32."""
    x = np.asarray(audio, np.float64)
    return ((x - x.mean()) / np.sqrt(x.var() + 1e-7)).astype(np.float32)


# ----------------------------------------------------------------------------------------------
# Modules (names = official state_dict names)
class ConvLayer(nn.Module):
    def __init__(self, cin, cout, k, s, group_norm):
        super().__init__()
        self.conv = nn.Conv1d(cin, cout, k, stride=s, bias=False)
        if group_norm:
            self.layer_norm = nn.GroupNorm(cout, cout, eps=1e-5, affine=True)
        else:
            self.layer_norm = None

    def forward(self, x):
        x = self.conv(x)
        if self.layer_norm is not None:
            x = self.layer_norm(x)
        return F.gelu(x)


class FeatureExtractor(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        layers = []
        cin = 1
        for i, (c, k, s) in enumerate(zip(cfg["conv_dim"], cfg["conv_kernel"], cfg["conv_stride"])):
            layers.append(ConvLayer(cin, c, k, s, i == 0))
            cin = c
        self.conv_layers = nn.ModuleList(layers)

    def forward(self, x):  # (1, 1, L) → (1, C, T50)
        for layer in self.conv_layers:
            x = layer(x)
        return x


class FeatureProjection(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.layer_norm = nn.LayerNorm(cfg["conv_dim"][-1], eps=1e-5)
        self.projection = nn.Linear(cfg["conv_dim"][-1], cfg["hidden_size"])

    def forward(self, x):
        return self.projection(self.layer_norm(x))


class PosConvEmbed(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        h, k = cfg["hidden_size"], cfg["pos_conv_kernel"]
        conv = nn.Conv1d(h, h, k, padding=k // 2, groups=cfg["pos_conv_groups"], bias=True)
        self.conv = torch.nn.utils.weight_norm(conv, name="weight", dim=2)
        self.drop_last = (k % 2 == 0)

    def forward(self, x):  # (1, T, H)
        y = self.conv(x.transpose(1, 2))
        if self.drop_last:
            y = y[:, :, :-1]
        return F.gelu(y).transpose(1, 2)


class SelfAttention(nn.Module):
    def __init__(self, h, heads):
        super().__init__()
        self.heads = heads
        self.head_dim = h // heads
        self.scaling = self.head_dim ** -0.5
        self.q_proj = nn.Linear(h, h)
        self.k_proj = nn.Linear(h, h)
        self.v_proj = nn.Linear(h, h)
        self.out_proj = nn.Linear(h, h)

    def forward(self, x):  # (1, T, H)
        b, t, h = x.shape
        q = (self.q_proj(x) * self.scaling).view(b, t, self.heads, self.head_dim).transpose(1, 2)
        k = self.k_proj(x).view(b, t, self.heads, self.head_dim).transpose(1, 2)
        v = self.v_proj(x).view(b, t, self.heads, self.head_dim).transpose(1, 2)
        a = torch.softmax(q @ k.transpose(-1, -2), dim=-1)
        o = (a @ v).transpose(1, 2).reshape(b, t, h)
        return self.out_proj(o)


class FeedForward(nn.Module):
    def __init__(self, h, inter):
        super().__init__()
        self.intermediate_dense = nn.Linear(h, inter)
        self.output_dense = nn.Linear(inter, h)

    def forward(self, x):
        return self.output_dense(F.gelu(self.intermediate_dense(x)))


class EncoderLayer(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        h = cfg["hidden_size"]
        self.attention = SelfAttention(h, cfg["num_heads"])
        self.layer_norm = nn.LayerNorm(h, eps=1e-5)
        self.feed_forward = FeedForward(h, cfg["intermediate_size"])
        self.final_layer_norm = nn.LayerNorm(h, eps=1e-5)

    def forward(self, x):
        h = self.layer_norm(x + self.attention(x))
        return self.final_layer_norm(h + self.feed_forward(h))


class Encoder(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.pos_conv_embed = PosConvEmbed(cfg)
        self.layer_norm = nn.LayerNorm(cfg["hidden_size"], eps=1e-5)
        self.layers = nn.ModuleList([EncoderLayer(cfg) for _ in range(cfg["num_layers"])])

    def forward(self, x):
        x = x + self.pos_conv_embed(x)
        x = self.layer_norm(x)
        for layer in self.layers:
            x = layer(x)
        return x


class AudioEncoder(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.feature_extractor = FeatureExtractor(cfg)
        self.feature_projection = FeatureProjection(cfg)
        self.encoder = Encoder(cfg)


class MotionDecoder(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        f = cfg["feature_dim"]
        mods = []
        for _ in range(4):
            mods += [nn.Linear(f, f), nn.LeakyReLU(cfg["leaky_slope"])]
        self.decoder = nn.Sequential(*mods)
        self.final_out_layer = nn.Linear(f, cfg["vertice_dim"])

    def forward(self, x):
        return self.final_out_layer(self.decoder(x))


class Imitator(nn.Module):
    def __init__(self, cfg):
        super().__init__()
        self.cfg = check_config(cfg)
        f = cfg["feature_dim"]
        self.audio_encoder = AudioEncoder(cfg)
        self.audio_feature_map = nn.Linear(cfg["hidden_size"], f)
        layer = nn.TransformerDecoderLayer(d_model=f, nhead=cfg["decoder_heads"],
                                           dim_feedforward=cfg["decoder_ffn"], dropout=0.0,
                                           activation="relu", layer_norm_eps=1e-5,
                                           batch_first=True, norm_first=False)
        self.transformer_decoder = nn.TransformerDecoder(layer, num_layers=cfg["decoder_layers"])
        self.obj_vector = nn.Linear(cfg["num_identity_classes"], f, bias=False)
        self.vertice_map_r = MotionDecoder(cfg)


def positional_table(n, d, mode):
    """(n, d): the term added to tokens 0..n-1 (pe[0] for every token in imitator-constant)."""
    pos = torch.arange(n, dtype=torch.float32).unsqueeze(1) if mode == "sinusoidal" \
        else torch.zeros(n, 1)
    div = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
    pe = torch.zeros(n, d)
    pe[:, 0::2] = torch.sin(pos * div)
    pe[:, 1::2] = torch.cos(pos * div)
    return pe


# ----------------------------------------------------------------------------------------------
# Initialisation
def init_random(model, seed, offset_scale=5e-3):
    """Deterministic random weights: every affine/bias non-trivial, offsets ~1e-3..1e-2 m."""
    g = torch.Generator().manual_seed(int(seed))

    def rn(shape, std):
        return torch.randn(shape, generator=g) * std

    with torch.no_grad():
        sd = {}
        for name, p in model.named_parameters():
            shape = p.shape
            if name.endswith("conv.weight"):  # feature extractor, [out, in, k]
                fan = shape[1] * shape[2]
                v = rn(shape, math.sqrt(2.0 / fan))
            elif name.endswith("weight_v"):
                v = rn(shape, 1.0)
            elif name.endswith("weight_g"):
                fan = shape[-1] * model.cfg["hidden_size"] // model.cfg["pos_conv_groups"]
                v = (0.5 + torch.rand(shape, generator=g)) * math.sqrt(1.0 / fan) * 4.0
            elif ("layer_norm" in name or ".norm" in name) and name.endswith("weight"):
                v = 1.0 + rn(shape, 0.1)
            elif name.startswith("vertice_map_r.final_out_layer"):
                if name.endswith("weight"):
                    v = rn(shape, offset_scale / math.sqrt(shape[1]))
                else:
                    v = rn(shape, 0.4 * offset_scale)
            elif name.endswith("bias") or name.endswith("in_proj_bias"):
                v = rn(shape, 0.1)
            elif name == "obj_vector.weight":
                v = rn(shape, 0.5)
            elif p.dim() == 2:
                v = rn(shape, 1.0 / math.sqrt(shape[1]))
            else:
                raise RuntimeError("no init rule for " + name)
            sd[name] = v
        for name, p in model.named_parameters():
            p.copy_(sd[name])
    return model


def build_model(config, seed=0):
    model = Imitator(check_config(config))
    init_random(model, seed)
    model.eval()
    return model


# ----------------------------------------------------------------------------------------------
# Forward (naive released-code loop)
class DropoutReplay:
    """Train-mode dropout in the viseme decoder with given masks (the exact check of lipbench's
    FeatureOptions::dropout, docs/MODEL.md "Draw order").

    While active, the decoder's dropout modules (dropout, dropout1/2/3) have p, its two
    nn.MultiheadAttention modules have dropout p and are in train mode, and
    torch.nn.functional.dropout -- what nn.Dropout and F.multi_head_attention_forward's attention-
    weight dropout both call -- is replaced by one that multiplies by keep / (1 - p) (as ATen's
    dropout: noise = bernoulli(1 - p).div_(1 - p); input * noise) with the next mask from `keep`.
    The flags are consumed in PyTorch's call order: per step (n = prefix length) the positional
    encoding's (1, n, F); per layer the self-attention weights (heads, n, n) -- flags only for
    columns j <= r, row-major per head --, dropout1 (1, n, F), the cross-attention weights
    (heads, n, T) -- flags only at [h, r, r] --, dropout2 (1, n, F), the feed-forward dropout
    (1, n, ffn), dropout3 (1, n, F). Entries without a flag multiply an exactly-zero weight and
    get 1. Every call's shape is checked, and `done()` checks that every flag was used.
    """

    def __init__(self, p, keep, cfg):
        self.p = float(p)
        self.keep = np.asarray(keep, np.uint8).reshape(-1)
        self.pos = 0
        self.calls = 0
        self.L = cfg["decoder_layers"]
        self.heads = cfg["decoder_heads"]

    def _take(self, k):
        if self.pos + k > self.keep.size:
            raise ValueError("DropoutReplay: %d flags given, more needed" % self.keep.size)
        out = self.keep[self.pos:self.pos + k]
        self.pos += k
        return torch.from_numpy(out.astype(np.float32))

    def _mask(self, shape):
        per_step = 1 + 6 * self.L
        kind = self.calls % per_step
        self.calls += 1
        kind = "ppe" if kind == 0 else ("sa", "d1", "ca", "d2", "ff", "d3")[(kind - 1) % 6]
        if kind in ("sa", "ca"):
            h, n, m = shape
            if h != self.heads:
                raise ValueError("DropoutReplay: %s weights of shape %s" % (kind, tuple(shape)))
            mask = torch.ones(h, n, m)
            for hh in range(h):
                for r in range(n):
                    if kind == "sa":
                        mask[hh, r, :r + 1] = self._take(r + 1)
                    else:
                        mask[hh, r, r] = self._take(1)[0]
            return mask
        if len(shape) != 3 or shape[0] != 1:
            raise ValueError("DropoutReplay: %s input of shape %s" % (kind, tuple(shape)))
        return self._take(int(np.prod(shape))).reshape(tuple(shape))

    def done(self):
        return self.pos == self.keep.size

    class _Active:
        def __init__(self, replay, model):
            self.r, self.model = replay, model

        def __enter__(self):
            r = self.r
            self.saved = F.dropout
            dec = self.model.transformer_decoder

            def replayed(input, p=0.5, training=True, inplace=False):
                if not training or p == 0.0:
                    return input
                if abs(p - r.p) > 1e-12:
                    raise ValueError("DropoutReplay: dropout p %g, expected %g" % (p, r.p))
                noise = r._mask(input.shape).to(input.dtype).div_(1 - p)
                return input * noise

            F.dropout = replayed  # nn.Dropout and multi_head_attention_forward look it up here
            for layer in dec.layers:
                for m in (layer.dropout, layer.dropout1, layer.dropout2, layer.dropout3):
                    m.p = r.p
                layer.self_attn.dropout = r.p
                layer.multihead_attn.dropout = r.p
            dec.train()
            return self

        def __exit__(self, *exc):
            F.dropout = self.saved
            dec = self.model.transformer_decoder
            for layer in dec.layers:
                for m in (layer.dropout, layer.dropout1, layer.dropout2, layer.dropout3):
                    m.p = 0.0
                layer.self_attn.dropout = 0.0
                layer.multihead_attn.dropout = 0.0
            dec.eval()
            return False

    def active(self, model):
        return DropoutReplay._Active(self, model)


def run_decoder_naive(model, memory, first_token=None, replay=None):
    """memory (1, T, F) → viseme features (T, F): the released loop, re-running over the prefix.

    first_token (None = the model config's "first_token"):
    "zeros": token 0 is zeros at every step (the official code since its style-leak fix).
    "style": the released code's quirk (token 0 becomes obj_vector(one_hot) from step 1 on, so the
    final row 0 comes from the style token unless T30 = 1); needs model._style set by the caller.
    replay (a DropoutReplay or None): run the decoder in train mode with dropout p, the masks
    taken from the replay's keep flags (see DropoutReplay); None = eval mode, no dropout.
    """
    if replay is not None:
        with replay.active(model):
            return _run_decoder_loop(model, memory, first_token, replay)
    return _run_decoder_loop(model, memory, first_token, None)


def _run_decoder_loop(model, memory, first_token, replay):
    cfg = model.cfg
    if first_token is None:
        first_token = cfg["first_token"]
    if first_token not in FIRST_TOKEN_MODES:
        raise ValueError("first_token must be zeros or style, got %r" % (first_token,))
    t30 = memory.shape[1]
    f = cfg["feature_dim"]
    pe = positional_table(t30, f, cfg["positional_encoding"])
    tokens = torch.zeros(1, 1, f)
    out = None
    for i in range(t30):
        n = i + 1
        inp = tokens.clone()
        if first_token == "style" and i > 0:
            inp[:, 0] = model._style
        inp = inp + pe[:n].unsqueeze(0)
        if replay is not None:  # the official PositionalEncoding: dropout(x + pe)
            inp = F.dropout(inp, p=replay.p, training=True)
        tgt_mask = torch.full((n, n), float("-inf")).triu(1)
        mem_mask = torch.full((n, t30), float("-inf"))
        idx = torch.arange(n)
        mem_mask[idx, idx] = 0.0
        out = model.transformer_decoder(inp, memory, tgt_mask=tgt_mask, memory_mask=mem_mask)
        tokens = torch.cat([tokens, out[:, -1:, :]], dim=1)
    return out[0]


@torch.no_grad()
def forward(model, audio, condition, template, trace=True, first_token=None, output_len=None, replay=None):
    """audio: float32 mono 16 kHz (not normalised); template (V, 3) or (V·3,).
    first_token: None = the model config's "first_token" ("zeros" | "style"); a value overrides it.
    output_len: None = T30 = int(T50/50·30) frames (the official predict); a number = the official
    style_forward's frame_num: wav2vec.py's linear_interpolation(hidden_states, 50, 30,
    output_len=frame_num) interpolates the CNN features to exactly that many frames and the decoder
    loop runs frame_num steps (bala1144/Imitator imitator/models/nn_model.py style_forward,
    commits f7bfa82 / 034e07d).
    replay: a DropoutReplay (train-mode dropout in the viseme decoder with given masks) or None.

    Returns dict of float32 numpy arrays: cnn (T50×C), interp (T30×C), encoder (T30×H),
    memory (T30×F), viseme (T30×F), vertices (T30×V·3), plus t50, t30.
    """
    cfg = model.cfg
    model.eval()
    x = torch.from_numpy(normalise_audio(audio)).view(1, 1, -1)
    ae = model.audio_encoder
    cnn = ae.feature_extractor(x)  # (1, C, T50)
    t50 = cnn.shape[2]
    if cnn_frames(x.shape[-1], cfg) != t50:
        raise AssertionError("T50 arithmetic disagrees with the convolutions")
    t30 = motion_frames(t50, cfg) if output_len is None else int(output_len)
    if t50 < 1 or t30 < 1:
        raise ValueError("audio too short: %d samples give %d output frames" % (x.shape[-1], t30))
    interp = F.interpolate(cnn, size=t30, mode="linear", align_corners=True)  # (1, C, T30)
    h = ae.feature_projection(interp.transpose(1, 2))
    enc = ae.encoder(h)
    memory = model.audio_feature_map(enc)
    onehot = torch.zeros(1, cfg["num_identity_classes"])
    onehot[0, int(condition)] = 1.0
    style = model.obj_vector(onehot)  # (1, F)
    model._style = style
    viseme = run_decoder_naive(model, memory, first_token, replay)
    if replay is not None and not replay.done():
        raise ValueError("DropoutReplay: %d of %d flags used" % (replay.pos, replay.keep.size))
    offsets = model.vertice_map_r(viseme + style)
    tmpl = torch.from_numpy(np.asarray(template, np.float32).reshape(1, -1))
    verts = offsets + tmpl
    res = {"vertices": verts.numpy().astype(np.float32), "t50": t50, "t30": t30}
    if trace:
        res.update({
            "cnn": cnn[0].T.contiguous().numpy(),
            "interp": interp[0].T.contiguous().numpy(),
            "encoder": enc[0].numpy(),
            "memory": memory[0].numpy(),
            "viseme": viseme.numpy(),
        })
    return res


# ----------------------------------------------------------------------------------------------
# Second implementation of the viseme decoder: numpy float64, key/value cache, O(T²)
def _ln(x, w, b, eps=1e-5):
    m = x.mean(-1, keepdims=True)
    v = ((x - m) ** 2).mean(-1, keepdims=True)
    return (x - m) / np.sqrt(v + eps) * w + b


def decode_cached_numpy(sd, memory, cfg, style=None):
    """sd: name → numpy array (official names); memory (T, F). Returns (T, F) float64.

    Each step computes q/k/v for the new token only and attends over the cached keys/values; the
    cross-attention of row i is out_proj(v_proj(memory_i)) (its mask leaves one column open).
    With `style` given, token 0 is the style vector from step 1 on (released-code mode); with
    T30 = 1 only step 0 runs, so row 0 then comes from the zero token.
    """
    f = cfg["feature_dim"]
    nh = cfg["decoder_heads"]
    hd = f // nh
    t30 = memory.shape[0]
    mem = np.asarray(memory, np.float64)
    pe = positional_table(t30, f, cfg["positional_encoding"]).numpy().astype(np.float64)
    L = cfg["decoder_layers"]
    P = {k: np.asarray(v, np.float64) for k, v in sd.items() if k.startswith("transformer_decoder")}

    def lp(l, name):
        return P["transformer_decoder.layers.%d.%s" % (l, name)]

    # cross-attention values per layer depend on the layer input only through nothing: memory is
    # the same for every layer, so out_proj(v_proj(mem)) is precomputed per layer.
    cross = []
    for l in range(L):
        W = lp(l, "multihead_attn.in_proj_weight")
        b = lp(l, "multihead_attn.in_proj_bias")
        v = mem @ W[2 * f:].T + b[2 * f:]
        cross.append(v @ lp(l, "multihead_attn.out_proj.weight").T + lp(l, "multihead_attn.out_proj.bias"))

    def run(cache, token, pos):
        """One token through all layers; appends its k/v to cache[l]. Returns the output row."""
        x = token + pe[pos]
        for l in range(L):
            W = lp(l, "self_attn.in_proj_weight")
            b = lp(l, "self_attn.in_proj_bias")
            q = (x @ W[:f].T + b[:f]) / math.sqrt(hd)
            k = x @ W[f:2 * f].T + b[f:2 * f]
            v = x @ W[2 * f:].T + b[2 * f:]
            cache[l][0].append(k)
            cache[l][1].append(v)
            K = np.stack(cache[l][0]).reshape(-1, nh, hd)
            V = np.stack(cache[l][1]).reshape(-1, nh, hd)
            qh = q.reshape(nh, hd)
            s = np.einsum("hd,thd->ht", qh, K)
            s = np.exp(s - s.max(-1, keepdims=True))
            s /= s.sum(-1, keepdims=True)
            o = np.einsum("ht,thd->hd", s, V).reshape(f)
            sa = o @ lp(l, "self_attn.out_proj.weight").T + lp(l, "self_attn.out_proj.bias")
            x = _ln(x + sa, lp(l, "norm1.weight"), lp(l, "norm1.bias"))
            x = _ln(x + cross[l][pos], lp(l, "norm2.weight"), lp(l, "norm2.bias"))
            ff = np.maximum(x @ lp(l, "linear1.weight").T + lp(l, "linear1.bias"), 0.0)
            ff = ff @ lp(l, "linear2.weight").T + lp(l, "linear2.bias")
            x = _ln(x + ff, lp(l, "norm3.weight"), lp(l, "norm3.bias"))
        return x

    out = np.zeros((t30, f))
    cache = [([], []) for _ in range(L)]
    prev = run(cache, np.zeros(f), 0)  # step 0
    out[0] = prev
    if style is not None and t30 > 1:  # released mode: token 0 changes to the style vector from step 1 on
        cache = [([], []) for _ in range(L)]
        out[0] = run(cache, np.asarray(style, np.float64).reshape(f), 0)
    for i in range(1, t30):
        prev = run(cache, prev, i)
        out[i] = prev
    return out


# ----------------------------------------------------------------------------------------------
# safetensors, written and read by hand
def write_safetensors(path, tensors, metadata=None):
    """tensors: name → float32 array/tensor (stored F32 LE). metadata: dict of str → str."""
    header = {}
    if metadata is not None:
        header["__metadata__"] = {k: str(v) for k, v in metadata.items()}
    blobs = []
    off = 0
    for name, t in tensors.items():
        a = t.detach().cpu().numpy() if isinstance(t, torch.Tensor) else np.asarray(t)
        a = np.ascontiguousarray(a, dtype="<f4")
        raw = a.tobytes()
        header[name] = {"dtype": "F32", "shape": list(a.shape), "data_offsets": [off, off + len(raw)]}
        blobs.append(raw)
        off += len(raw)
    h = json.dumps(header, separators=(",", ":")).encode("utf-8")
    h += b" " * ((8 - len(h) % 8) % 8)
    tmp = path + ".tmp"
    # One buffer written in 2 MiB-aligned pieces: Linux then holds the file in the page cache as
    # 2 MiB folios, which a reader's mapping gets with one page-table entry each (see
    # MappedFile::open); tensor-sized writes at odd offsets leave 4 KiB pages.
    data = b"".join([struct.pack("<Q", len(h)), h] + blobs)
    piece = 2 << 20
    with open(tmp, "wb") as fh:
        view = memoryview(data)
        for o in range(0, len(data), piece):
            fh.write(view[o:o + piece])
    os.replace(tmp, path)


def read_safetensors(path):
    """Returns ({name: float32 numpy array}, metadata dict). F32/F16/BF16/F64 only."""
    with open(path, "rb") as fh:
        data = fh.read()
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n].decode("utf-8"))
    meta = header.pop("__metadata__", {}) or {}
    base = 8 + n
    out = {}
    for name, e in header.items():
        a, b = e["data_offsets"]
        raw = data[base + a:base + b]
        dt = e["dtype"]
        if dt == "F32":
            arr = np.frombuffer(raw, "<f4")
        elif dt == "F16":
            arr = np.frombuffer(raw, "<f2").astype(np.float32)
        elif dt == "F64":
            arr = np.frombuffer(raw, "<f8").astype(np.float32)
        elif dt == "BF16":
            arr = (np.frombuffer(raw, "<u2").astype(np.uint32) << 16).view(np.float32)
        else:
            raise ValueError("%s: unsupported dtype %s for %s" % (path, dt, name))
        out[name] = arr.reshape(e["shape"]).copy()
    return out, meta


POS_G = "audio_encoder.encoder.pos_conv_embed.conv.weight_g"
POS_V = "audio_encoder.encoder.pos_conv_embed.conv.weight_v"
POS_P0 = "audio_encoder.encoder.pos_conv_embed.conv.parametrizations.weight.original0"
POS_P1 = "audio_encoder.encoder.pos_conv_embed.conv.parametrizations.weight.original1"


def model_tensors(model, parametrized=False):
    """Official name → float32 numpy array (what a lipbench model file holds)."""
    out = {}
    for k, v in model.state_dict().items():
        a = v.detach().cpu().numpy().astype(np.float32)
        if parametrized and k == POS_G:
            k = POS_P0
        elif parametrized and k == POS_V:
            k = POS_P1
        out[k] = a
    return out


def model_metadata(cfg):
    return {"format": FORMAT, "config": json.dumps(check_config(cfg))}


def save_model(model, path, parametrized=False):
    write_safetensors(path, model_tensors(model, parametrized), model_metadata(model.cfg))


def load_model(path):
    tensors, meta = read_safetensors(path)
    if meta.get("format") != FORMAT:
        raise ValueError("%s: not a %s file" % (path, FORMAT))
    cfg = check_config(json.loads(meta["config"]))
    model = Imitator(cfg)
    sd = {}
    for k, v in tensors.items():
        if k == POS_P0:
            k = POS_G
        elif k == POS_P1:
            k = POS_V
        sd[k] = torch.from_numpy(v)
    ignored = [k for k in sd if k == "PPE.pe" or k.endswith("masked_spec_embed") or k.startswith("lm_head.")]
    for k in ignored:
        del sd[k]
    model.load_state_dict(sd, strict=True)
    model.eval()
    return model


# ----------------------------------------------------------------------------------------------
# Audio helpers
def read_wav(path):
    """16-bit PCM wav → (float32 mono = int16/32768, sample rate)."""
    with wave.open(path, "rb") as w:
        ch, sw, sr, n = w.getnchannels(), w.getsampwidth(), w.getframerate(), w.getnframes()
        raw = w.readframes(n)
    if sw != 2:
        raise ValueError("%s: only 16-bit PCM is supported" % path)
    x = np.frombuffer(raw, "<i2").astype(np.float32) / 32768.0
    x = x.reshape(-1, ch).mean(axis=1).astype(np.float32)
    return x, sr


def write_wav(path, int16_samples, sr=16000):
    with wave.open(path, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(sr)
        w.writeframes(np.asarray(int16_samples, "<i2").tobytes())


def resample(x, sr_in, sr_out=16000, half_taps=32):
    """Blackman-windowed sinc resampler (numpy). Not libsamplerate: small differences expected."""
    if sr_in == sr_out:
        return np.asarray(x, np.float32)
    x = np.asarray(x, np.float64)
    n_out = int(round(len(x) * sr_out / sr_in))
    cutoff = min(1.0, sr_out / sr_in) * 0.95
    t = np.arange(n_out) * (sr_in / sr_out)
    out = np.zeros(n_out)
    base = np.floor(t).astype(np.int64)
    for j in range(-half_taps + 1, half_taps + 1):
        idx = base + j
        d = t - idx
        u = np.clip(d / half_taps, -1.0, 1.0)  # Blackman window over ±half_taps
        win = 0.42 + 0.5 * np.cos(np.pi * u) + 0.08 * np.cos(2 * np.pi * u)
        k = cutoff * np.sinc(cutoff * d) * win
        valid = (idx >= 0) & (idx < len(x))
        out[valid] += k[valid] * x[idx[valid]]
    return out.astype(np.float32)


# ----------------------------------------------------------------------------------------------
def self_check(verbose=True):
    """Naive torch loop vs numpy KV-cache decoder; T50/T30 arithmetic."""
    ok = True
    for n, (e50, e30) in [(16000, (49, 29)), (65680, (205, 122))]:
        t50 = cnn_frames(n, FULL)
        t30 = motion_frames(t50, FULL)
        if verbose:
            print("samples %d → T50 %d, T30 %d (expected %d, %d)" % (n, t50, t30, e50, e30))
        ok &= (t50, t30) == (e50, e30)
    rng = np.random.default_rng(3)
    for mode in ("imitator-constant", "sinusoidal"):
        cfg = preset("tiny", positional_encoding=mode)
        for first in ("zeros", "style"):
            model = build_model(cfg, seed=11)
            audio = (rng.standard_normal(12000) * 0.1).astype(np.float32)
            res = forward(model, audio, 3, np.zeros((50, 3), np.float32), first_token=first)
            sd = {k: v.numpy() for k, v in model.state_dict().items()}
            style = model._style.numpy()[0] if first == "style" else None
            ref = decode_cached_numpy(sd, res["memory"], cfg, style)
            d = float(np.abs(ref - res["viseme"]).max())
            if verbose:
                print("%-18s first=%-5s T30=%d naive vs cached max|Δ| = %.3g" % (mode, first, res["t30"], d))
            ok &= d < 1e-5
    # The model config decides the mode (forward's argument is only an override), and it survives
    # save/load; T30 = 1 (720 samples: T50 = 2) runs step 0 only, so row 0 is the zero token's.
    import tempfile
    cfg = preset("tiny", first_token="style")
    model = build_model(cfg, seed=12)
    audio = (rng.standard_normal(9000) * 0.1).astype(np.float32)
    tmpl = np.zeros((50, 3), np.float32)
    by_cfg = forward(model, audio, 1, tmpl)["viseme"]
    explicit = forward(model, audio, 1, tmpl, first_token="style")["viseme"]
    zeros = forward(model, audio, 1, tmpl, first_token="zeros")["viseme"]
    with tempfile.TemporaryDirectory() as td:
        path = os.path.join(td, "m.safetensors")
        save_model(model, path)
        loaded = load_model(path)
    reloaded = forward(loaded, audio, 1, tmpl)["viseme"]
    cfg_ok = (loaded.cfg["first_token"] == "style" and np.array_equal(by_cfg, explicit)
              and np.array_equal(by_cfg, reloaded) and float(np.abs(by_cfg[0] - zeros[0]).max()) > 1e-4
              and check_config({k: v for k, v in FULL.items() if k != "first_token"})["first_token"] == "zeros")
    if verbose:
        print("config first_token=style drives forward, survives save/load: %s" % cfg_ok)
    ok &= cfg_ok
    n1 = 720
    e1 = (cnn_frames(n1, cfg), motion_frames(cnn_frames(n1, cfg), cfg))
    short = (rng.standard_normal(n1) * 0.1).astype(np.float32)
    st = forward(model, short, 1, tmpl)
    zt = forward(model, short, 1, tmpl, first_token="zeros")
    sd = {k: v.numpy() for k, v in model.state_dict().items()}
    ref = decode_cached_numpy(sd, st["memory"], cfg, model._style.numpy()[0])
    d1 = float(np.abs(ref - st["viseme"]).max())
    single_ok = (e1 == (2, 1) and st["t30"] == 1 and d1 < 1e-5
                 and np.array_equal(st["viseme"], zt["viseme"]))
    if verbose:
        print("T30 = 1 (%d samples → T50 %d, T30 %d): style == zeros, naive vs cached max|Δ| = %.3g"
              % (n1, e1[0], e1[1], d1))
    ok &= single_ok
    # output_len = T30 is the default length; another length gives that many rows.
    same = forward(model, audio, 1, tmpl, output_len=motion_frames(cnn_frames(audio.size, cfg), cfg))["viseme"]
    longer = forward(model, audio, 1, tmpl, output_len=by_cfg.shape[0] + 4)["viseme"]
    len_ok = np.array_equal(same, by_cfg) and longer.shape == (by_cfg.shape[0] + 4, cfg["feature_dim"])
    if verbose:
        print("output_len = T30 equals the default, T30 + 4 gives T30 + 4 rows: %s" % len_ok)
    ok &= len_ok
    return ok


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("random", help="write a random model")
    r.add_argument("--preset", default="tiny", choices=sorted(PRESETS))
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--vertice-dim", type=int)
    r.add_argument("--positional-encoding")
    r.add_argument("--first-token", choices=FIRST_TOKEN_MODES, help="config first_token (default zeros)")
    r.add_argument("--parametrized", action="store_true", help="parametrizations.weight.original0/1 names")
    r.add_argument("--out", required=True)
    u = sub.add_parser("run", help="predict one sequence")
    u.add_argument("--model", required=True)
    u.add_argument("--audio", required=True, help=".wav (16-bit PCM, resampled to 16 kHz) or .npy float32 16 kHz")
    u.add_argument("--template", required=True)
    u.add_argument("--condition", type=int, default=2)
    u.add_argument("--out", required=True)
    u.add_argument("--threads", type=int, default=os.cpu_count() or 1)
    u.add_argument("--trace", help="folder for the intermediate activations")
    u.add_argument("--time", action="store_true", help="print the forward time")
    u.add_argument("--first-token", choices=FIRST_TOKEN_MODES,
                   help="override the model config's first_token")
    fe = sub.add_parser("features", help="viseme features of one sequence (the official style_forward options)")
    fe.add_argument("--model", required=True)
    fe.add_argument("--audio", required=True, help=".npy float32 16 kHz")
    fe.add_argument("--condition", type=int, default=0, help="the style (first_token style)")
    fe.add_argument("--frames", type=int, help="output_len (style_forward's frame_num); default T30")
    fe.add_argument("--dropout", type=float, default=0.0, help="train-mode dropout p in the viseme decoder")
    fe.add_argument("--keep", help="the keep flags, one byte each (0/1), in lipbench's draw order")
    fe.add_argument("--out", required=True, help="features (frames, feature_dim) float32 .npy")
    sub.add_parser("check", help="naive loop vs KV cache, T50/T30 arithmetic")
    a = ap.parse_args()
    if a.cmd == "random":
        ov = {}
        if a.vertice_dim:
            ov["vertice_dim"] = a.vertice_dim
        if a.positional_encoding:
            ov["positional_encoding"] = a.positional_encoding
        if a.first_token:
            ov["first_token"] = a.first_token
        m = build_model(preset(a.preset, **ov), a.seed)
        save_model(m, a.out, a.parametrized)
        print("wrote", a.out)
    elif a.cmd == "run":
        torch.set_num_threads(a.threads)
        m = load_model(a.model)
        if a.audio.endswith(".npy"):
            audio = np.load(a.audio).astype(np.float32)
        else:
            audio, sr = read_wav(a.audio)
            audio = resample(audio, sr, 16000)
        tmpl = np.load(a.template).astype(np.float32)
        t0 = time.perf_counter()
        res = forward(m, audio, a.condition, tmpl, trace=bool(a.trace), first_token=a.first_token)
        dt = time.perf_counter() - t0
        np.save(a.out, res["vertices"])
        if a.trace:
            os.makedirs(a.trace, exist_ok=True)
            for k in ("cnn", "interp", "encoder", "memory", "viseme"):
                np.save(os.path.join(a.trace, k + ".npy"), res[k])
        if a.time:
            print("forward: %.3f s (T50 %d, T30 %d, %d threads)" % (dt, res["t50"], res["t30"], a.threads))
    elif a.cmd == "features":
        torch.set_num_threads(1)
        m = load_model(a.model)
        audio = np.load(a.audio).astype(np.float32)
        replay = None
        if a.dropout > 0:
            if not a.keep:
                sys.exit("features: --dropout needs --keep (the masks to replay)")
            replay = DropoutReplay(a.dropout, np.fromfile(a.keep, np.uint8), m.cfg)
        v = m.cfg["vertice_dim"] // 3
        res = forward(m, audio, a.condition, np.zeros((v, 3), np.float32), trace=True,
                      output_len=a.frames, replay=replay)
        np.save(a.out, res["viseme"].astype(np.float32))
    elif a.cmd == "check":
        ok = self_check()
        print("OK" if ok else "FAILED")
        sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
