"""The benches' speech-like test audio and zero templates, the same bytes for every runner bench.

    /usr/bin/python3 bench/bench_audio.py WORK [--template NAME=SHAPE ...]

Writes WORK/a4.wav, a20.wav and a60.wav (16 kHz mono 16-bit PCM: a 180 Hz tone, amplitude-modulated
at 3 Hz, plus noise; one numpy generator seeded 0 draws 4 s, then 20 s, then 60 s, so a4 and a20
are those of every earlier bench run) and, per --template, WORK/NAME as zeros of SHAPE
("5023,3" or "15069"), float32.
"""
import argparse
import wave

import numpy as np

p = argparse.ArgumentParser()
p.add_argument("work")
p.add_argument("--template", action="append", default=[], metavar="NAME=SHAPE")
a = p.parse_args()
for spec in a.template:
    name, shape = spec.split("=")
    np.save("%s/%s" % (a.work, name), np.zeros(tuple(int(s) for s in shape.split(",")), np.float32))
rng = np.random.default_rng(0)
for sec in (4, 20, 60):
    n = 16000 * sec
    t = np.arange(n) / 16000.0
    x = 0.3 * np.sin(2 * np.pi * 180 * t) * (0.5 + 0.5 * np.sin(2 * np.pi * 3 * t)) + 0.05 * rng.standard_normal(n)
    pcm = np.clip(np.round(x * 32768), -32768, 32767).astype("<i2")
    with wave.open("%s/a%d.wav" % (a.work, sec), "wb") as f:
        f.setnchannels(1)
        f.setsampwidth(2)
        f.setframerate(16000)
        f.writeframes(pcm.tobytes())
