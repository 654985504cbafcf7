// `lipbench report`: report.md, a self-contained report.html, metrics.json (and report.tex) from
// eval result JSONs; with --data, lip-distance plots (and heat maps) of the methods are drawn too
// (pipeline/report.hpp).
#include <cstdio>
#include <cstdlib>
#include <memory>

#include "cli/commands.hpp"
#include "pipeline/report.hpp"
#include "reports/headless.hpp"

namespace lipbench::cli {

void add_report(CLI::App& app) {
  auto a = std::make_shared<pipeline::ReportRequest>();
  auto quiet = std::make_shared<bool>(false);
  auto* c = app.add_subcommand("report", "report.md, self-contained report.html, metrics.json (and report.tex) from eval results");
  c->add_option("--results", a->results, "Result JSONs of `lipbench eval --json`, one per method")->required()->expected(1, -1);
  c->add_option("--out", a->out, "Output folder")->required();
  c->add_option("--title", a->title, "Report title")->capture_default_str();
  c->add_option("--images", a->images, "Extra PNG files to include, comma-separated (PNGs already in --out are included too)");
  c->add_flag("--latex", a->latex, "Also write a booktabs table report.tex");
  c->add_option("--layout", a->layout,
                "Ablation table first, from the results' \"ablation\" field (lipbench ablate): ablation-refs (rows by "
                "number of reference sequences, seed Table 1) or stages (initial / stage 1 / stage 2, seed Table 2); "
                "also writes ablation.csv and ablation.tex")
      ->check(CLI::IsMember({"ablation-refs", "stages", "ablation-stages"}));
  c->add_option("--published", a->published, "Published reference rows: a table name (seed-table1, seed-table2), a JSON file, or auto (the bundled tables for the results' dataset and split)")->expected(1, -1);
  c->add_option("--bootstrap", a->bootstrap, "Bootstrap resamples for 95% CIs over sequences (0 = none)")->capture_default_str();
  c->add_option("--seed", a->seed, "Seed of the bootstrap")->capture_default_str();
  // plots
  c->add_option("--data", a->e.data, "Ground truth: draw lip-distance plots of the methods (predictions from the results' pred paths or --pred)");
  c->add_option("--pred", a->preds, "Prediction folders/stores for the plots (default: the results' pred paths)")->expected(1, -1);
  c->add_option("--sequences", a->sequences, "Sequences to plot, comma-separated (default: the first --plots sequences all methods have)");
  c->add_option("--plots", a->plots, "Number of lip-distance plots when --sequences is not given")->capture_default_str();
  c->add_flag("--heatmaps", a->heatmaps, "Also draw per-vertex error heat maps (first plotted subject)");
  auto* viewer = c->add_option("--viewer", a->viewer.sequences,
                               "Sequences of the interactive viewer in report.html, comma-separated (needs --data; default: "
                               "the worst and the best sequence of the first result by lip_max)");
  c->add_flag("!--no-viewer", a->viewer.on, "No interactive viewer in report.html")->excludes(viewer);
  c->add_option("--viewer-limit", a->viewer.limit_mb,
                "Most MB (10^6 bytes) of viewer data in report.html; sequences that would exceed it are left out, with a note")
      ->capture_default_str();
  c->add_flag("!--no-dtw", a->dtw, "No DTW alignment lines in the plots");
  add_region_options(c, a->e);
  add_prediction_options(c, a->e);  // without --pred-fps, the first result's pred.fps
  c->add_flag("--quiet", *quiet, "No summary line on stdout, no notes on stderr");
  c->add_flag("--as-printed", a->as_printed,
              "Also an \"As printed\" section (report.md, report.html, stdout): each result's metrics in the scale its "
              "preset's paper prints them; every result needs a protocol block (eval --protocol)");
  c->callback([a, quiet, viewer] {
    a->viewer_given = viewer->count() > 0;
    // where Debian's libjs-three is (LIPBENCH_THREE_DIR overrides it: another copy, or none for a test)
    if (const char* dir = std::getenv("LIPBENCH_THREE_DIR")) a->viewer.three_dir = dir;
    if (!a->e.data.empty()) reports::require_renderer("report --data");  // its figures: before any work
    if (!*quiet) a->on_note = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
    const pipeline::ReportFolder f = pipeline::write_report_folder(*a);
    for (const auto& w : f.warnings) std::fprintf(stderr, "warning: %s\n", w.c_str());
    if (*quiet) return;
    std::printf("wrote %s/report.md, report.html, metrics.json%s%s (%zu methods, %zu figures)\n", a->out.c_str(),
                a->latex ? ", report.tex" : "", a->layout.empty() ? "" : ", ablation.csv, ablation.tex", f.methods,
                f.figures);
    std::printf("%s", f.as_printed_markdown.c_str());
  });
}

}  // namespace lipbench::cli
