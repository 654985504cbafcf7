#!/usr/bin/env python3
"""A port of FaceFormer's vocaset/process_voca_data.py (github.com/EvelynFan/FaceFormer), used as the
independent reference for `lipbench preprocess vocaset` (tests/preprocess/faceformer_layout_test.cpp).

Same logic as the original script:
  - data_verts.npy memory-mapped; subj_seq_to_idx.pkl loaded with pickle's default encoding,
    raw_audio_fixed.pkl with encoding='latin1';
  - vertices_npy/<sub>_<seq>.npy: for each (sub, seq) of subj_seq_to_idx, the rows
    face_vert_mmap[array_idx] for `frame, array_idx in subj_seq_to_idx[sub][seq].items()` (the
    dict's iteration order), stacked with np.array and reshaped to (-1, vertices_dim), np.save'd;
  - wav/<sub>_<seq>.wav: for each (sub, seq) of raw_audio, the 'audio' array written at its
    'sample_rate'.
Differences, none of which changes the output for VOCASET-shaped data:
  - the `wave` module writes the wav instead of scipy.io.wavfile (scipy is not installed here); for a
    1-D int16 array both write a mono 16-bit PCM file with the same samples;
  - --raw/--out folders instead of one flag per file; vertices_dim defaults to V*3 of data_verts.npy
    (the original's default is 5023*3, FLAME's);
  - the map is opened read-only (the original asks for 'r+', which it never uses to write).

Usage: /usr/bin/python3 tools/faceformer_process.py --raw RAW_DIR --out OUT_DIR [--vertices_dim N]
"""
import argparse
import os
import pickle
import wave

import numpy as np


def load_data(raw):
    face_vert_mmap = np.load(os.path.join(raw, "data_verts.npy"), mmap_mode="r")
    with open(os.path.join(raw, "raw_audio_fixed.pkl"), "rb") as f:
        raw_audio = pickle.load(f, encoding="latin1")
    with open(os.path.join(raw, "subj_seq_to_idx.pkl"), "rb") as f:
        data2array_verts = pickle.load(f)
    return face_vert_mmap, raw_audio, data2array_verts


def generate_vertices_npy(out_dir, vertices_dim, face_vert_mmap, data2array_verts):
    os.makedirs(out_dir, exist_ok=True)
    for sub in data2array_verts.keys():
        for seq in data2array_verts[sub].keys():
            name = sub + "_" + seq
            vertices_npy = []
            for frame, array_idx in data2array_verts[sub][seq].items():
                vertices_npy.append(face_vert_mmap[array_idx])
            vertices_npy = np.array(vertices_npy).reshape(-1, vertices_dim)
            np.save(os.path.join(out_dir, name), vertices_npy)


def write_wav(path, rate, data):
    data = np.asarray(data)
    if data.dtype != np.int16 or data.ndim != 1:
        raise SystemExit("%s: this port writes 1-D int16 audio only, got %s %s" % (path, data.dtype, data.shape))
    with wave.open(path, "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(int(rate))
        w.writeframes(data.astype("<i2").tobytes())


def generate_wav(out_dir, raw_audio):
    os.makedirs(out_dir, exist_ok=True)
    for sub in raw_audio.keys():
        for seq in raw_audio[sub].keys():
            name = sub + "_" + seq
            write_wav(os.path.join(out_dir, name + ".wav"), raw_audio[sub][seq]["sample_rate"],
                      raw_audio[sub][seq]["audio"])


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--raw", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--vertices_dim", type=int, default=0)
    args = p.parse_args()
    face_vert_mmap, raw_audio, data2array_verts = load_data(args.raw)
    dim = args.vertices_dim or int(np.prod(face_vert_mmap.shape[1:]))
    generate_vertices_npy(os.path.join(args.out, "vertices_npy"), dim, face_vert_mmap, data2array_verts)
    generate_wav(os.path.join(args.out, "wav"), raw_audio)


if __name__ == "__main__":
    main()
