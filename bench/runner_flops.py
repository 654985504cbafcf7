#!/usr/bin/env python3
"""Forward-pass FLOP count of the Imitator network (docs/MODEL.md) for n audio samples at 16 kHz.

Counts multiply-adds × 2 of the matrix products (convolutions, linears, attention); element-wise
work is left out. `decoder_cached` is what lipbench's key/value-cached decoder does,
`decoder_naive` what the released loop does (re-running the decoder over the prefix each step).
    runner_flops.py CONFIG_JSON N_SAMPLES     → one JSON line
"""
import json
import sys


def flops(cfg, n):
    L, cin, cnn = n, 1, 0
    for c, k, s in zip(cfg["conv_dim"], cfg["conv_kernel"], cfg["conv_stride"]):
        L = (L - k) // s + 1
        cnn += 2 * L * c * cin * k
        cin = c
    t50 = L
    T = int(t50 / cfg["input_fps"] * cfg["output_fps"])
    H, I, nh = cfg["hidden_size"], cfg["intermediate_size"], cfg["num_heads"]
    proj = 2 * T * cin * H
    pos = 2 * T * H * (H // cfg["pos_conv_groups"]) * cfg["pos_conv_kernel"]
    layer = 2 * T * (4 * H * H + 2 * H * I) + 2 * 2 * T * T * H
    enc = cfg["num_layers"] * layer
    D, F = cfg["feature_dim"], cfg["decoder_ffn"]
    afm = 2 * T * H * D
    per_tok = 2 * (3 * D * D + D * D + 2 * D * F)  # self-attn projections, out_proj, FFN
    cross = 2 * T * 2 * D * D
    dec_cached = cfg["decoder_layers"] * (T * per_tok + sum(2 * 2 * (t + 1) * D for t in range(T)) + cross)
    # naive: step t re-runs the layer over t+1 tokens (projections, FFN, attention t+1 × t+1, cross-attn t+1 rows)
    dec_naive = cfg["decoder_layers"] * sum((t + 1) * per_tok + 2 * 2 * (t + 1) ** 2 * D + 2 * (t + 1) * 2 * D * D
                                           for t in range(T))
    motion = 2 * T * (4 * D * D + D * cfg["vertice_dim"])
    total = cnn + proj + pos + enc + afm + dec_cached + motion
    return {"t50": t50, "t30": T, "cnn": cnn, "pos_conv": pos, "encoder_layers": enc, "decoder_cached": dec_cached,
            "decoder_naive": dec_naive, "motion": motion, "total_cached": total,
            "total_naive": total - dec_cached + dec_naive}


if __name__ == "__main__":
    cfg = json.loads(open(sys.argv[1]).read()) if not sys.argv[1].startswith("{") else json.loads(sys.argv[1])
    print(json.dumps(flops(cfg, int(sys.argv[2]))))
