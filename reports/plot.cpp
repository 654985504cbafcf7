#include "reports/plot.hpp"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <memory>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/strings.hpp"
#include "reports/render_plugin.hpp"

namespace lipbench::reports {

Rgb method_colour(size_t i) {
  // Okabe–Ito / tab10 colours, red left out (it is the ground truth's).
  static const Rgb palette[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44}, {148, 103, 189},
                                {140, 86, 75},  {227, 119, 194}, {23, 190, 207}, {188, 189, 34},
                                {127, 127, 127}};
  return palette[i % (sizeof palette / sizeof palette[0])];
}

LineChart lip_distance_chart(const LipDistanceCurves& c) {
  LineChart ch;
  ch.title = "Lip distance: " + c.sequence;
  ch.x_label = "time (s)";
  ch.y_label = "lip distance (mm)";
  const double dt = c.fps > 0 ? 1.0 / c.fps : 1.0;
  auto times = [&](size_t n) {
    std::vector<double> t(n);
    for (size_t i = 0; i < n; ++i) t[i] = static_cast<double>(i) * dt;
    return t;
  };
  if (!c.dtw_path.empty() && !c.methods.empty()) {
    const auto& p = c.methods.front().second;
    PlotSeries s;
    s.name = "DTW match (ground truth - " + c.methods.front().first + ")";
    s.colour = {120, 120, 120};
    s.alpha = 150;
    s.width = 1.0f;
    s.segments = true;
    const size_t n = c.dtw_path.size();
    const size_t step = std::max<size_t>(1, (n + c.max_dtw_lines - 1) / std::max<size_t>(1, c.max_dtw_lines));
    for (size_t k = 0; k < n; k += step) {
      auto [i, j] = c.dtw_path[k];
      if (i < 0 || j < 0 || static_cast<size_t>(i) >= c.gt.size() || static_cast<size_t>(j) >= p.size())
        throw InputError("dtw path", "index (" + std::to_string(i) + ", " + std::to_string(j) + ") outside the curves");
      s.x.push_back(static_cast<double>(i) * dt);
      s.y.push_back(c.gt[static_cast<size_t>(i)]);
      s.x.push_back(static_cast<double>(j) * dt);
      s.y.push_back(p[static_cast<size_t>(j)]);
    }
    ch.series.push_back(std::move(s));
  }
  if (!c.gt.empty()) {  // empty: a prediction drawn without ground truth
    PlotSeries g;
    g.name = "ground truth";
    g.x = times(c.gt.size());
    g.y = c.gt;
    g.colour = kGroundTruthRed;
    g.width = 3.0f;
    ch.series.push_back(std::move(g));
  }
  for (size_t m = 0; m < c.methods.size(); ++m) {
    PlotSeries s;
    s.name = c.methods[m].first;
    s.x = times(c.methods[m].second.size());
    s.y = c.methods[m].second;
    s.colour = method_colour(m);
    ch.series.push_back(std::move(s));
  }
  return ch;
}

std::string chart_format(const std::string& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".png" || ext == ".svg" || ext == ".pdf") return ext.substr(1);
  throw InputError(path, (ext.empty() ? std::string("no file extension") : "unknown image format '" + ext + "'") +
                             ": a chart is written as .png, .svg or .pdf, chosen by the extension");
}

void render_line_chart(const LineChart& chart, const std::vector<std::string>& paths) {
  if (paths.empty()) throw OptionError("out", "no file to write the chart to");
  const std::string& first = paths.front();
  if (chart.series.empty()) throw InputError(first, "nothing to plot");
  for (const auto& s : chart.series) {
    if (s.x.size() != s.y.size())
      throw InputError(first, "series '" + s.name + "' has " + std::to_string(s.x.size()) + " x and " +
                                  std::to_string(s.y.size()) + " y values");
    if (s.x.empty()) throw InputError(first, "series '" + s.name + "' is empty");
    for (size_t i = 0; i < s.x.size(); ++i)
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]))
        throw InputError(first, "series '" + s.name + "' has a non-finite value at point " + std::to_string(i));
  }
  std::vector<std::string> formats;
  for (size_t i = 0; i < paths.size(); ++i) {
    formats.push_back(chart_format(paths[i]));
    for (size_t k = 0; k < i; ++k)
      if (paths[k] == paths[i]) throw InputError(paths[i], "given twice as an output");
  }

  const plugin::Api& api = plugin::api();  // before any file is created: a missing plugin leaves nothing
  // Every output's temporary file is created here, before anything is drawn: a folder that does not
  // exist or cannot be written fails now with the system's reason (VTK's writers would only say
  // "cannot open", and log a false "Ran out of disk space").
  std::vector<std::unique_ptr<AtomicFile>> files;
  std::vector<plugin::Target> targets;
  for (size_t i = 0; i < paths.size(); ++i) {
    files.push_back(std::make_unique<AtomicFile>(paths[i]));
    files.back()->write("");
    targets.push_back({files.back()->temp_path(), paths[i], formats[i]});
  }
  plugin::Failure fail;
  api.draw_line_chart(chart, targets, fail);
  plugin::rethrow(fail);
  std::vector<AtomicFile*> all;
  for (auto& f : files) all.push_back(f.get());
  commit_together(all);
}

void render_line_chart(const LineChart& chart, const std::string& path) {
  render_line_chart(chart, std::vector<std::string>{path});
}

}  // namespace lipbench::reports
