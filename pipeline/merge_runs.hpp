#pragma once
/// \file merge_runs.hpp
/// The shards of `lipbench run --data D --split S --shard K/N` and their exact merge (docs/SCALE.md
/// "Sharded runs and sweeps"). The unit of the split is the sequence id: shard K/N predicts the
/// K-th share (pipeline/shard.hpp) of the split's sorted sequence ids, each with every condition
/// the condition rule gives it (`<seq>.npy`, or one `<seq>_condition_<subject>.npy` per condition),
/// writes each prediction atomically into the common output folder and, last, its record
/// `run.shard-KKKK-of-NNNN.json` (run_shard_record_name): a shard whose record is there finished.
///
/// A shard record is the run.json of the whole run with
///   - "inputs.sequences" (and, under seen-self-unseen-all, "conditions.files") counting the
///     shard's own sequences (files);
///   - "shard": {"kind": "run", "index": K, "count": N, "unit": "sequence",
///     "split_sequences": n, "split_files": f, "sequences": [its ids, sorted], "files": [its file names]}.
/// merge_run_records gives back the run.json the unsharded run writes (dump(2) + "\n"), equal but
/// for "lipbench.command":
///
///   std::vector<std::pair<std::string, nlohmann::json>> shards = {{"pred/run.shard-0001-of-0002.json", j1}, ...};
///   write_file_atomic("pred/run.json", pipeline::merge_run_records(shards, command_line).dump(2) + "\n");
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/shard.hpp"

namespace lipbench::pipeline {

/// "run.shard-0002-of-0004.json": the record of shard 2/4 inside the output folder (at least
/// four digits each, so that the records of one run sort by their index).
std::string run_shard_record_name(const Shard& s);

/// Whether `j` is a shard record of `lipbench run` ("format": "lipbench-run-v1" and
/// "shard.kind": "run"): what `lipbench merge` dispatches on.
bool is_run_shard_record(const nlohmann::json& j);

/// Whether `name` (a file name) is the name of a shard record (run.shard-*-of-*.json).
bool is_run_shard_record_name(const std::string& name);

/// The run.json of the unsharded run from the records of all its shards, in any order: the first
/// shard's record without "shard", with the sequence (and file) counts of the whole split and
/// "lipbench.command" set to `command_line` (kept from shard 1 when empty).
/// Refused (FormatError naming the file and the field; nothing is returned):
///   - a record that is not a run shard record, or whose "shard" block is malformed;
///   - shards of different splits into N ("shard.count"), two shards with one index
///     ("shard.index") or sharing a sequence ("shard.sequences"), a shard missing (its record's
///     file name is named), a shard whose sequences are not its share of the whole split;
///   - records that differ in anything but the command and the shard's counts (model hash,
///     inputs, conditions, style, version...): the first field that differs is named;
///   - a record whose folder holds a `.npy` file that no shard wrote, or lacks one a shard lists
///     (checked for every folder of the records that exists).
nlohmann::json merge_run_records(const std::vector<std::pair<std::string, nlohmann::json>>& shards,
                                 const std::string& command_line = "");

}  // namespace lipbench::pipeline
