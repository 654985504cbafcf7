#!/usr/bin/env python3
"""Writes every golden fixture the C++ tests read, with the real producers (numpy, pickle, h5py).

Run by ctest (fixture `make_fixtures`) with Debian's /usr/bin/python3:
    /usr/bin/python3 tools/make_fixtures.py --out build/fixtures
Each module in tools/fixtures/ has a `write(outdir)` function that writes its own files.
"""
import argparse
import importlib
import os
import sys

MODULES = [
    "npy_fixtures",
    "pickle_fixtures",
    "audio_fixtures",
    "mesh_fixtures",
    "h5_fixtures",
    "safetensors_fixtures",
    "torch_fixtures",
    "regions_fixtures",
    "dataset_fixtures",
    "eval_fixtures",
    "trust_fixtures",
    "mesh_pred_fixtures",
    "imitator_fixtures",
    "imitator_feature_fixtures",
    "adapt_fixtures",
    "biwi_fixtures",
    "multiface_fixtures",
    "faceformer_pth_fixtures",
    "flame_fixtures",
    "flame_param_fixtures",
    "blendshape_fixtures",
    "mead_fixtures",
]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "fixtures"))
    for name in MODULES:
        # Every module must import: a missing one would leave its tests without fixtures, and
        # those tests fail (test_files.hpp require_fixture) rather than skip.
        mod = importlib.import_module(name)
        mod.write(args.out)
    print("fixtures written to", args.out)


if __name__ == "__main__":
    main()
