"""Dask (Debian's python3-distributed) scoring shards of a data set on a local cluster of two worker
processes and merging them (docs/PYTHON.md "Dask", docs/SCALE.md "Dask"): the merged result equals
the single-process lipbench.eval but for lipbench.command. Skipped, saying so, without distributed."""
import logging

import pytest

import lipbench

distributed = pytest.importorskip(
    "distributed", reason="LIPBENCH_TEST_SKIPPED: Dask's distributed is not installed (Debian python3-distributed; ./run.sh test installs it)")


# ---- the example of docs/PYTHON.md "Dask", as written there ----
def score_shard(data, pred, split, shard):
    import lipbench
    return lipbench.eval(data, pred, split=split, shard=shard)


def eval_on_dask(client, data, pred, split, shards):
    futures = [client.submit(score_shard, data, pred, split, f"{k}/{shards}") for k in range(1, shards + 1)]
    return lipbench.merge(client.gather(futures))
# ---- end of the example ----


def without_command(j):
    j = dict(j)
    j["lipbench"] = {k: v for k, v in j["lipbench"].items() if k != "command"}
    return j


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster, timeout="60s") as c:
        c.wait_for_workers(2, timeout=60)
        yield c


@pytest.mark.parametrize("split,shards", [(None, 2), (None, 3), ("train", 4)])
def test_dask_shards_merge_into_the_single_process_result(client, tiny, split, shards):
    whole = lipbench.eval(tiny.data, tiny.pred_dir, split=split)
    merged = eval_on_dask(client, tiny.data, tiny.pred_dir, split, shards)
    assert without_command(merged) == without_command(whole)
    assert len(merged["sequences"]) == len(whole["sequences"]) > 0
    assert merged["lipbench"]["command"] != whole["lipbench"]["command"]


def test_dask_ran_the_shards_in_two_worker_processes(client, tiny):
    import os
    futures = [client.submit(lambda d, p, k: (os.getpid(), len(score_shard(d, p, None, f"{k}/4")["sequences"])),
                             tiny.data, tiny.pred_dir, k, pure=False, workers=[w])
               for k, w in zip(range(1, 5), sorted(client.scheduler_info()["workers"]) * 2)]
    results = client.gather(futures)
    pids = {pid for pid, _ in results}
    assert len(pids) == 2 and os.getpid() not in pids, pids
    assert sum(n for _, n in results) == len(tiny.pred)
