// `lipbench ablate refs|stages`: the Imitator paper's Table 1 (number of reference sequences) and Table 2
// (adaptation stages) protocols end to end on any dataset and model (pipeline/ablate.hpp,
// docs/ADAPT.md).
#include <cstdio>
#include <memory>

#include "cli/commands.hpp"
#include "pipeline/ablate.hpp"
#include "reports/headless.hpp"

namespace lipbench::cli {

void add_ablate(CLI::App& app) {
  struct Args {
    pipeline::AblateRequest r;
    std::string shard;
    bool quiet = false;
  };
  auto* c = app.add_subcommand("ablate", "The Imitator paper's adaptation ablations: Table 1 (refs) and Table 2 (stages)");
  c->require_subcommand(1);
  for (const std::string kind : {"refs", "stages"}) {
    auto a = std::make_shared<Args>();
    pipeline::AblateRequest& r = a->r;
    r.kind = kind;
    auto* s = c->add_subcommand(kind, kind == "refs" ? "Adapt with 1, 4, 10, 20 references; Table 1 and Fig. 1"
                                                     : "Initial style / after stage 1 / after stage 2; Table 2 and Fig. 2");
    add_adapt_options(s, r.adapt, false);
    if (kind == "refs")
      s->add_option("--refs", r.refs_list, "Numbers of reference sequences (a seeded draw; smaller sets are prefixes)")
          ->capture_default_str();
    else
      s->add_option("--refs", r.stage_refs, "Reference sequences for the stages")->capture_default_str();
    s->add_option("--test-split", r.test_split, "Split holding the subject's test sentences")->capture_default_str();
    s->add_option("--sequence", r.sequence, "Test sequence of the figure (default: the first)");
    s->add_option("--out", r.out, "Output folder: tables, figure, results/, pred/, logs/")->required();
    s->add_flag("--force", r.force, "Replace an existing non-empty output folder (with --shard: remove a complete sweep's tables)");
    s->add_option("--shard", a->shard,
                  "Run only shard K of N (K/N, 1-based) of the sweep's jobs (refs: one per count; stages: the initial "
                  "style and the two-stage adaptation), sorted by id, into --out beside the other shards' outputs, with "
                  "the result ablation.shard-KKKK-of-NNNN.json instead of the tables and figure; auto: the task of a "
                  "Slurm job array. `lipbench merge` joins the shards into the tables (docs/SCALE.md)");
    s->add_flag("--quiet", a->quiet, "No summary and no prediction progress");
    s->callback([a, kind] {
      if (!a->shard.empty()) a->r.shard = pipeline::parse_shard(a->shard);
      // Its figure: before the adaptations, not after (a shard draws none).
      if (!a->r.shard) reports::require_renderer("ablate " + kind);
      a->r.adapt.command_line = g_command_line;
      a->r.progress = !a->quiet;
      const pipeline::AblateResult res = pipeline::run_ablate(a->r);
      if (a->quiet) return;
      if (a->r.shard) {
        std::string jobs;
        for (const std::string& j : res.jobs) jobs += (jobs.empty() ? "" : ", ") + j;
        std::printf("ran %zu job%s of the sweep (shard %s)%s%s → %s\n", res.jobs.size(), res.jobs.size() == 1 ? "" : "s",
                    a->r.shard->text().c_str(), jobs.empty() ? "" : ": ", jobs.c_str(), res.shard_file.c_str());
        return;
      }
      std::printf("%s\n", res.table_markdown.c_str());
      std::printf("wrote %s/%s.{md,csv,json,tex}, %s, results/, pred/, logs/\n", a->r.out.c_str(), res.table_stem.c_str(),
                  res.figure.c_str());
    });
  }
}

}  // namespace lipbench::cli
