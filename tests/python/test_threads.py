"""lipbench.score, lipbench.eval and Scorer called from many Python threads (docs/PYTHON.md,
"Threads, the GIL and Ctrl-C"): the results equal the same calls made one after the other, one
Scorer can be shared by threads, and the GIL is released while the C++ work runs — checked by a
second Python thread making progress while the first is inside the call, not by timing speed-ups."""
import os
import pickle
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import lipbench

THREADS = 4


def pairs(n, T=240, V=300, seed=11):
    """n (gt, pred) pairs at 30 fps, metres: a face near the origin plus millimetre motion and noise."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        g = (rng.normal(0, 0.05, (V, 3))[None] + rng.normal(0, 2e-3, (T, V, 3))).astype(np.float32)
        p = (g + rng.normal(0, 1e-3, g.shape)).astype(np.float32)
        out.append((g, p))
    return out


LIPS = np.arange(0, 300, 7)
KW = dict(regions={"lips": LIPS}, lip_pair=(3, 5), sanity_checks=False)


def in_threads(fn, items):
    """fn over items from THREADS threads at once (each thread takes the next item); results in item order."""
    with ThreadPoolExecutor(max_workers=THREADS) as ex:
        return list(ex.map(fn, items))


def test_score_from_threads_equals_sequential():
    ps = pairs(12)
    sequential = [lipbench.score(g, p, **KW) for g, p in ps]
    assert all(set(s) >= {"lip_max", "lip_sync", "l2_face"} for s in sequential)
    for _ in range(3):
        assert in_threads(lambda gp: lipbench.score(gp[0], gp[1], **KW), ps) == sequential


def test_eval_from_threads_equals_sequential(tiny):
    kw = dict(metrics="lip_max,l2_face,lip_sync,mve", lip_pair=tiny.pair())
    one = lipbench.eval(tiny.data, tiny.pred_dir, **kw)
    results = in_threads(lambda _: lipbench.eval(tiny.data, tiny.pred_dir, **kw), range(2 * THREADS))
    assert all(r == one for r in results)
    assert len(one["sequences"]) == len(tiny.pred)


def test_one_scorer_shared_by_threads():
    # Before the Scorer waited for its lock with the GIL released, two threads adding to one Scorer
    # deadlocked (one held the lock and wanted the GIL, the other held the GIL and wanted the lock);
    # such a deadlock holds the GIL, so it shows as the ctest TIMEOUT rather than as this assert.
    ps = pairs(16, T=400)
    s = lipbench.Scorer(**KW)
    per_sequence = {}

    def work(k):
        for i in range(k, len(ps), THREADS):
            per_sequence[f"seq{i:02d}"] = s.add(ps[i][0], ps[i][1], sequence_id=f"seq{i:02d}", subject="S")

    done = threading.Event()
    reads = []

    def reader():  # result() and len() while the adds run: each sees a consistent Scorer
        while not done.is_set():
            n = len(s)
            if n:
                r = s.result()
                reads.append((n, len(r["sequences"]), r["coverage"]["scored"]))
            time.sleep(0)

    threads = [threading.Thread(target=work, args=(k,), daemon=True) for k in range(THREADS)]
    watcher = threading.Thread(target=reader, daemon=True)
    watcher.start()
    for t in threads:
        t.start()
    deadline = time.monotonic() + 120
    for t in threads:
        t.join(timeout=max(0.0, deadline - time.monotonic()))
    done.set()
    watcher.join(timeout=max(1.0, deadline - time.monotonic()))
    assert not any(t.is_alive() for t in threads + [watcher]), "Scorer calls from several threads did not finish (deadlock)"
    assert all(n <= m == c <= len(ps) for n, m, c in reads), reads
    assert len(s) == len(ps)
    shared = s.result()

    # The same sequences added one after the other, in the order the threads' adds finished.
    order = [q["id"] for q in shared["sequences"]]
    assert sorted(order) == sorted(per_sequence)
    alone = lipbench.Scorer(**KW)
    for sid in order:
        i = int(sid[3:])
        assert alone.add(ps[i][0], ps[i][1], sequence_id=sid, subject="S") == per_sequence[sid]
    assert alone.result() == shared


def test_scorer_ids_stay_unique_across_threads():
    # Default ids count the sequences added and being added: concurrent adds never collide.
    ps = pairs(8, T=60)
    s = lipbench.Scorer(**KW)
    in_threads(lambda gp: s.add(gp[0], gp[1]), ps)
    ids = sorted(q["id"] for q in s.result()["sequences"])
    assert ids == sorted(f"sequence_{i}" for i in range(len(ps)))
    with pytest.raises(lipbench.InputError, match="already added"):
        s.add(ps[0][0], ps[0][1], sequence_id="sequence_3")
    assert len(s) == len(ps)


# ---- the GIL is released during the C++ work -------------------------------------------------

def progress_during(call):
    """Runs call() in a second thread while this thread counts its own loop turns; returns the
    turns made within the middle 60 % of the call and the call's duration. With the GIL held for
    the whole call, this thread could not run during it at all."""
    span, error = [], []

    def work():
        try:
            t0 = time.perf_counter()
            call()
            span.extend([t0, time.perf_counter()])
        except BaseException as e:  # reported below, in the test's thread
            error.append(e)

    ticks = []
    t = threading.Thread(target=work)
    t.start()
    while t.is_alive():
        ticks.append(time.perf_counter())
        time.sleep(0)
    t.join()
    if error:
        raise error[0]
    t0, t1 = span
    inside = [x for x in ticks if t0 + 0.2 * (t1 - t0) < x < t1 - 0.2 * (t1 - t0)]
    return len(inside), t1 - t0


def long_pair(T=4000, V=10, seed=6):
    # lip_sync of 4000 frames: a 4000 x 4000 DTW, tens of milliseconds on one thread, little memory
    rng = np.random.default_rng(seed)
    g = rng.normal(0, 0.05, (T, V, 3)).astype(np.float32)
    return g, g + rng.normal(0, 1e-3, g.shape).astype(np.float32)


def test_score_lets_other_threads_run():
    g, p = long_pair()
    n, wall = progress_during(lambda: lipbench.score(g, p, metrics=["lip_sync"], lip_pair=(1, 2), sanity_checks=False))
    assert n >= 20, (n, wall)


def test_scorer_add_lets_other_threads_run():
    g, p = long_pair()
    s = lipbench.Scorer(metrics=["lip_sync"], lip_pair=(1, 2), sanity_checks=False)
    n, wall = progress_during(lambda: s.add(g, p))
    assert n >= 20, (n, wall)
    assert len(s) == 1


def test_eval_lets_other_threads_run(tmp_path):
    # A FaceFormer-layout set of two long sequences (60 fps ground truth, 30 fps predictions).
    os.makedirs(tmp_path / "data" / "vertices_npy")
    os.makedirs(tmp_path / "pred")
    for k in range(2):
        g, p = long_pair(seed=20 + k)
        sid = f"subjA_sentence{k + 1:02d}"
        g60 = np.repeat(g, 2, axis=0)
        np.save(tmp_path / "data" / "vertices_npy" / (sid + ".npy"), g60.reshape(len(g60), -1))
        np.save(tmp_path / "pred" / (sid + ".npy"), p.reshape(len(p), -1))
    with open(tmp_path / "masks.pkl", "wb") as f:
        pickle.dump({"lips": np.arange(10)}, f, protocol=2)
    kw = dict(regions=tmp_path / "masks.pkl", metrics="lip_sync", lip_pair=(1, 2), sanity_checks=False, threads=1)
    n, wall = progress_during(lambda: lipbench.eval(tmp_path / "data", tmp_path / "pred", **kw))
    assert n >= 20, (n, wall)
    assert len(lipbench.eval(tmp_path / "data", tmp_path / "pred", **kw)["sequences"]) == 2
