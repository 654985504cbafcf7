"""lipbench.eval(..., shard="K/N") and lipbench.merge(...): the shards of a job merged, from dicts
or from files, equal the unsharded lipbench.eval and `lipbench eval --json` (the unsharded run is
the oracle) but for lipbench.command; the shares follow the split of the sorted ids worked by hand;
refusals are lipbench.InputError naming the input and the field (docs/SCALE.md)."""
import json

import pytest

import lipbench
from conftest import run_cli


def without_command(j):
    j = json.loads(json.dumps(j))
    j["lipbench"].pop("command")
    return j


def test_merged_shards_equal_unsharded_eval(tiny, tmp_path):
    whole = lipbench.eval(tiny.data, tiny.pred_dir)
    n_ids = len(whole["sequences"])
    assert n_ids == len(tiny.gt)  # one prediction per sequence: the job's ids are the sequences
    for n in (1, 2, 3, n_ids + 2):
        shards = [lipbench.eval(tiny.data, tiny.pred_dir, shard=f"{k}/{n}") for k in range(1, n + 1)]
        # shard k of n holds the sorted ids [floor((k-1) n_ids / n), floor(k n_ids / n))
        ids = sorted(tiny.gt)
        for k, s in enumerate(shards, start=1):
            assert s["shard"]["shard_ids"] == ids[(k - 1) * n_ids // n: k * n_ids // n]
            assert [q["id"] for q in s["sequences"]] == s["shard"]["shard_ids"]
        merged = lipbench.merge(list(reversed(shards)))
        assert merged["lipbench"]["command"].startswith("lipbench.merge(")
        assert without_command(merged) == without_command(whole)
    # from files, as `eval --shard` writes them, and written with json=
    files = []
    for k in (1, 2):
        f = tmp_path / f"s{k}.json"
        rc, _, err = run_cli("eval", "--data", tiny.data, "--pred", tiny.pred_dir, "--shard", f"{k}/2", "--json", f, "--quiet")
        assert rc == 0, err
        files.append(f)
    out = tmp_path / "all.json"
    rc, _, err = run_cli("eval", "--data", tiny.data, "--pred", tiny.pred_dir, "--json", tmp_path / "whole.json", "--quiet")
    assert rc == 0, err
    merged = lipbench.merge([files[1], str(files[0])], json=out)
    cli_whole = json.loads((tmp_path / "whole.json").read_text())
    assert without_command(merged) == without_command(cli_whole)
    assert without_command(json.loads(out.read_text())) == without_command(cli_whole)


def test_shard_and_merge_errors(tiny):
    with pytest.raises(lipbench.InputError, match="shard: the shard K of '0/2' must be in"):
        lipbench.eval(tiny.data, tiny.pred_dir, shard="0/2")
    s1 = lipbench.eval(tiny.data, tiny.pred_dir, shard="1/2")
    with pytest.raises(lipbench.InputError, match=r"results\[0\]: shard.index: shard 2/2 is missing"):
        lipbench.merge([s1])
    with pytest.raises(lipbench.InputError, match=r"results\[1\]: shard.index: shard 1/2 is also results\[0\]"):
        lipbench.merge([s1, s1])
    other = lipbench.eval(tiny.data, tiny.pred_dir, shard="2/2", metrics="lip_max")
    with pytest.raises(lipbench.InputError, match=r"results\[1\]: metrics: not as in results\[0\]"):
        lipbench.merge([s1, other])
    with pytest.raises(lipbench.InputError, match=r"results\[0\]: shard: missing: not a shard result"):
        lipbench.merge([lipbench.eval(tiny.data, tiny.pred_dir)])
