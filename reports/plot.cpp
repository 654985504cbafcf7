#include "reports/plot.hpp"

#include <vtkAxis.h>
#include <vtkBrush.h>
#include <vtkChartLegend.h>
#include <vtkChartXY.h>
#include <vtkContextScene.h>
#include <vtkContextView.h>
#include <vtkDoubleArray.h>
#include <vtkNew.h>
#include <vtkPDFExporter.h>
#include <vtkPNGWriter.h>
#include <vtkPen.h>
#include <vtkPlot.h>
#include <vtkPlotLine.h>
#include <vtkRenderWindow.h>
#include <vtkRect.h>
#include <vtkRenderer.h>
#include <vtkSVGExporter.h>
#include <vtkTable.h>
#include <vtkTextProperty.h>
#include <vtkWindowToImageFilter.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "reports/render_util.hpp"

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
  PlotSeries g;
  g.name = "ground truth";
  g.x = times(c.gt.size());
  g.y = c.gt;
  g.colour = kGroundTruthRed;
  g.width = 3.0f;
  ch.series.push_back(std::move(g));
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

namespace {

void style_text(vtkTextProperty* p, int size, bool bold = false) {
  p->SetFontSize(size);
  p->SetColor(0.1, 0.1, 0.1);
  p->SetBold(bold);
  p->SetFontFamilyToArial();
}

}  // namespace

void render_line_chart(const LineChart& chart, const std::string& png_path, const std::string& vector_path) {
  if (chart.series.empty()) throw InputError(png_path, "nothing to plot");
  for (const auto& s : chart.series) {
    if (s.x.size() != s.y.size())
      throw InputError(png_path, "series '" + s.name + "' has " + std::to_string(s.x.size()) + " x and " +
                                     std::to_string(s.y.size()) + " y values");
    if (s.x.empty()) throw InputError(png_path, "series '" + s.name + "' is empty");
    for (size_t i = 0; i < s.x.size(); ++i)
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]))
        throw InputError(png_path, "series '" + s.name + "' has a non-finite value at point " + std::to_string(i));
  }
  std::string vext;
  if (!vector_path.empty()) {
    vext = std::filesystem::path(vector_path).extension().string();
    std::transform(vext.begin(), vext.end(), vext.begin(), [](unsigned char ch) { return static_cast<char>(std::tolower(ch)); });
    if (vext != ".svg" && vext != ".pdf")
      throw InputError(vector_path, "vector output must end in .svg or .pdf");
  }

  vtkNew<vtkContextView> view;
  view->GetRenderer()->SetBackground(1.0, 1.0, 1.0);
  vtkRenderWindow* rw = view->GetRenderWindow();
  rw->SetOffScreenRendering(1);
  rw->SetSize(chart.width, chart.height);
  rw->SetMultiSamples(8);

  vtkNew<vtkChartXY> ch;
  view->GetScene()->AddItem(ch);
  ch->SetTitle(chart.title);
  // Fixed margins (pixels) around the plot area: the automatic layout of VTK 9.1 under-sizes the
  // left border for large tick labels and clips them. Left: tick labels + axis title; bottom:
  // tick labels + axis title; top: chart title.
  ch->SetLayoutStrategy(vtkChart::AXES_TO_RECT);
  const float left = 130, bottom = 75, right = 30, top = 55;
  ch->SetSize(vtkRectf(left, bottom, static_cast<float>(chart.width) - left - right,
                       static_cast<float>(chart.height) - bottom - top));
  style_text(ch->GetTitleProperties(), 22, true);
  ch->SetShowLegend(true);
  vtkChartLegend* legend = ch->GetLegend();
  legend->SetHorizontalAlignment(vtkChartLegend::RIGHT);
  legend->SetVerticalAlignment(vtkChartLegend::TOP);
  style_text(legend->GetLabelProperties(), 16);
  legend->GetBrush()->SetColor(255, 255, 255, 225);

  vtkAxis* xa = ch->GetAxis(vtkAxis::BOTTOM);
  vtkAxis* ya = ch->GetAxis(vtkAxis::LEFT);
  xa->SetTitle(chart.x_label);
  ya->SetTitle(chart.y_label);
  for (vtkAxis* a : {xa, ya}) {
    style_text(a->GetTitleProperties(), 18, true);
    style_text(a->GetLabelProperties(), 15);
    a->GetGridPen()->SetColor(220, 220, 220);
  }
  // Axis ranges with a little head room above the curves, so that lines do not touch the frame.
  double xmin = chart.series[0].x[0], xmax = xmin, ymin = chart.series[0].y[0], ymax = ymin;
  for (const auto& s : chart.series)
    for (size_t i = 0; i < s.x.size(); ++i) {
      xmin = std::min(xmin, s.x[i]);
      xmax = std::max(xmax, s.x[i]);
      ymin = std::min(ymin, s.y[i]);
      ymax = std::max(ymax, s.y[i]);
    }
  if (xmax <= xmin) xmax = xmin + 1;
  if (ymax <= ymin) ymax = ymin + 1;
  const double ypad = 0.08 * (ymax - ymin);
  xa->SetBehavior(vtkAxis::FIXED);
  ya->SetBehavior(vtkAxis::FIXED);
  xa->SetRange(xmin, xmax);
  double ylo = ymin - ypad;
  if (ymin >= 0 && ylo < 0) ylo = 0;  // distances: keep the axis at 0
  ya->SetRange(ylo, ymax + 2.5 * ypad);  // room for the legend at the top right

  std::vector<vtkSmartPointer<vtkTable>> tables;  // kept alive until rendered
  for (const auto& s : chart.series) {
    vtkNew<vtkTable> t;
    vtkNew<vtkDoubleArray> xs, ys;
    xs->SetName(chart.x_label.c_str());
    ys->SetName(s.name.c_str());
    xs->SetNumberOfValues(static_cast<vtkIdType>(s.x.size()));
    ys->SetNumberOfValues(static_cast<vtkIdType>(s.y.size()));
    for (size_t i = 0; i < s.x.size(); ++i) {
      xs->SetValue(static_cast<vtkIdType>(i), s.x[i]);
      ys->SetValue(static_cast<vtkIdType>(i), s.y[i]);
    }
    t->AddColumn(xs);
    t->AddColumn(ys);
    vtkPlot* p = ch->AddPlot(vtkChart::LINE);
    p->SetInputData(t, 0, 1);
    p->SetLabel(s.name);
    p->GetPen()->SetColor(s.colour[0], s.colour[1], s.colour[2], s.alpha);
    p->SetWidth(s.width);
    p->SetLegendVisibility(s.in_legend);
    if (auto* line = vtkPlotLine::SafeDownCast(p)) line->SetPolyLine(!s.segments);
    tables.emplace_back(t.GetPointer());
  }

  // vtkChartXY sizes its borders from the axis labels during a paint and applies them on the
  // next one: render twice so that the tick labels are not clipped.
  rw->Render();
  rw->Render();

  AtomicFile png(png_path);
  detail::write_window_png(rw, png, png_path);

  if (!vector_path.empty()) {
    AtomicFile vec(vector_path);
    if (vext == ".svg") {
      vtkNew<vtkSVGExporter> e;
      e->SetRenderWindow(rw);
      e->SetFileName(vec.temp_path().c_str());
      e->SetTitle(chart.title.c_str());
      e->SetTextAsPath(false);
      e->Write();
    } else {
      vtkNew<vtkPDFExporter> e;
      e->SetRenderWindow(rw);
      e->SetFileName(vec.temp_path().c_str());
      e->SetTitle(chart.title.c_str());
      e->Write();
    }
    detail::check_written(vec.temp_path(), vector_path, 0);
    vec.commit();
  }
  png.commit();
}

}  // namespace lipbench::reports
