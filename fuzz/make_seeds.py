#!/usr/bin/env python3
"""Seed corpora for the fuzz targets (bench/fuzz.sh): small files written by the real producers
(numpy, pickle, h5py, safetensors — tools/fixtures/*.py via tools/make_fixtures.py) plus the tiny
hand-made seeds committed in fuzz/seeds/<target>/.

    /usr/bin/python3 fuzz/make_seeds.py --fixtures build-fuzz/fixtures --out build-fuzz/seeds
"""
import argparse
import os
import random
import shutil
import struct
import zipfile

MAX_SEED = 16 * 1024  # bytes; larger fixtures only slow the fuzzers down

# target -> file extensions taken from the fixtures
EXTENSIONS = {
    "fuzz_npy": (".npy",),
    "fuzz_npz": (".npz",),
    "fuzz_pickle": (".pkl", ".pickle"),
    "fuzz_safetensors": (".safetensors",),
    "fuzz_regions": (".json", ".pkl", ".txt"),
}
MAX_PER_TARGET = 200


def fixture_files(root):
    for d, _, files in sorted(os.walk(root)):
        for f in sorted(files):
            p = os.path.join(d, f)
            if os.path.getsize(p) <= MAX_SEED:
                yield p


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--fixtures", required=True, help="folder written by tools/make_fixtures.py")
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    here = os.path.dirname(os.path.abspath(__file__))
    files = list(fixture_files(a.fixtures))
    counts = {}
    for target, exts in EXTENSIONS.items():
        out = os.path.join(a.out, target)
        os.makedirs(out, exist_ok=True)
        n = 0
        for p in files:
            if p.endswith(exts) and n < MAX_PER_TARGET:
                rel = os.path.relpath(p, a.fixtures).replace(os.sep, "__")
                shutil.copyfile(p, os.path.join(out, rel))
                n += 1
        counts[target] = n

    # fuzz_predictions: line 1 = --condition, then directory entries. Real folder listings of the
    # fixtures (every folder holding .npy files), plus the committed hand-made ones.
    out = os.path.join(a.out, "fuzz_predictions")
    os.makedirs(out, exist_ok=True)
    n = 0
    for d, _, fs in sorted(os.walk(a.fixtures)):
        names = sorted(f for f in fs if f.endswith(".npy"))
        if names and n < 50:
            with open(os.path.join(out, "listing_%03d" % n), "w") as f:
                f.write("\n" + "\n".join(names[:64]) + "\n")
            n += 1
    counts["fuzz_predictions"] = n

    # fuzz_torch: checkpoints written by torch.save (tools/fixtures/torch_fixtures.py) and their
    # data.pkl members.
    out = os.path.join(a.out, "fuzz_torch")
    os.makedirs(out, exist_ok=True)
    n = 0
    for p in files:
        if p.endswith((".pth", ".ckpt", ".tar")):
            f = os.path.relpath(p, a.fixtures).replace(os.sep, "__")
            shutil.copyfile(p, os.path.join(out, f))
            n += 1
            if zipfile.is_zipfile(p):
                with zipfile.ZipFile(p) as z:
                    for m in z.namelist():
                        if m.endswith("/data.pkl"):
                            with open(os.path.join(out, f + ".data.pkl"), "wb") as g:
                                g.write(z.read(m))
                            n += 1
    counts["fuzz_torch"] = n

    # fuzz_h5attrs: the input is a FuzzedDataProvider description (fuzz/fuzz_h5attrs.cpp), not a
    # file; seeds are random descriptions with every flag combination (deterministic).
    out = os.path.join(a.out, "fuzz_h5attrs")
    os.makedirs(out, exist_ok=True)
    rng = random.Random(9)
    for i in range(64):
        body = bytes(rng.randrange(256) for _ in range(rng.randrange(16, 400)))
        with open(os.path.join(out, "random_%02d" % i), "wb") as f:
            f.write(body + struct.pack("B", i % 32 | 0x03))  # FuzzedDataProvider reads flags from the end
    counts["fuzz_h5attrs"] = 64

    for target in os.listdir(os.path.join(here, "seeds")):
        src = os.path.join(here, "seeds", target)
        out = os.path.join(a.out, target)
        os.makedirs(out, exist_ok=True)
        for f in sorted(os.listdir(src)):
            shutil.copyfile(os.path.join(src, f), os.path.join(out, "committed_" + f))
            counts[target] = counts.get(target, 0) + 1
    for t in sorted(counts):
        print("seeds %-18s %d" % (t, counts[t]))


if __name__ == "__main__":
    main()
