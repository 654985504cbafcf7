// The VTK half of video.hpp, built into the rendering plugin (render_plugin.hpp): one offscreen
// window holding the title line, up to three mesh panels (ground truth | prediction | error heat
// map, one shared camera) and the lip-distance strip with its cursor; each frame is rendered once,
// read back once (glReadPixels) and handed to the FFmpeg encoder (video_encode.hpp).
//
// Speed (bench/RESULTS.md, "Videos"): the window has no multisampling — under Mesa's software
// rasteriser (llvmpipe, what a headless machine has) 8× MSAA took ~85 % of the time, and FXAA
// still half (no visible difference after H.264); vertex normals are computed here from the faces (one pass) instead
// of by vtkPolyDataNormals (cell links rebuilt every frame); a data frame shown by several video
// frames (--fps above the data's rate) is rendered once.
#include <vtkActor.h>
#include <vtkActor2D.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCoordinate.h>
#include <vtkFloatArray.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataMapper2D.h>
#include <vtkProperty.h>
#include <vtkProperty2D.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "core/error.hpp"
#include "reports/error_colours_vtk.hpp"
#include "reports/render_plugin.hpp"
#include "reports/video_encode.hpp"

namespace lipbench::reports::detail {
namespace {

const double kRed[3] = {214 / 255.0, 39 / 255.0, 40 / 255.0};
const double kBlue[3] = {31 / 255.0, 119 / 255.0, 180 / 255.0};
const double kInk[3] = {0.1, 0.1, 0.1};

/// Smooth vertex normals of frame `x` (V×3): the sum of the adjacent faces' area-weighted normals.
void vertex_normals(const float* x, const std::vector<std::array<int32_t, 3>>& faces, int64_t V, float* n) {
  std::fill(n, n + 3 * V, 0.0f);
  for (const auto& f : faces) {
    const float* a = x + 3 * static_cast<int64_t>(f[0]);
    const float* b = x + 3 * static_cast<int64_t>(f[1]);
    const float* c = x + 3 * static_cast<int64_t>(f[2]);
    const float u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    const float cr[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    for (int32_t i : f)
      for (int k = 0; k < 3; ++k) n[3 * static_cast<int64_t>(i) + k] += cr[k];
  }
  for (int64_t v = 0; v < V; ++v) {
    float* p = n + 3 * v;
    const float len = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]);
    if (len > 0) {
      p[0] /= len;
      p[1] /= len;
      p[2] /= len;
    } else {
      p[2] = 1.0f;
    }
  }
}

/// One mesh in motion: points and normals updated per frame, shared by the panels that show it.
struct Mesh {
  vtkNew<vtkPoints> pts;
  vtkNew<vtkFloatArray> normals;
  int64_t V = 0;
  void init(int64_t vertices) {
    V = vertices;
    pts->SetDataTypeToFloat();
    pts->SetNumberOfPoints(V);
    normals->SetNumberOfComponents(3);
    normals->SetNumberOfTuples(V);
    normals->SetName("Normals");
  }
  void set(const float* x, const std::vector<std::array<int32_t, 3>>& faces) {
    auto* p = static_cast<float*>(pts->GetData()->GetVoidPointer(0));
    std::memcpy(p, x, static_cast<size_t>(V) * 3 * sizeof(float));
    pts->Modified();
    vertex_normals(x, faces, V, normals->GetPointer(0));
    normals->Modified();
  }
};

/// A mesh panel: its renderer, the mesh's actor and the label on top.
struct Panel {
  vtkNew<vtkPolyData> poly;
  vtkNew<vtkPolyDataMapper> mapper;
  vtkNew<vtkActor> actor;
  vtkNew<vtkTextActor> label;
  vtkNew<vtkRenderer> ren;
};

void setup_panel(Panel& p, Mesh& m, vtkCellArray* tris, const std::string& label, const double rgb[3], double x0,
                 double x1, double y0, double y1, int font) {
  p.poly->SetPoints(m.pts);
  p.poly->SetPolys(tris);
  p.poly->GetPointData()->SetNormals(m.normals);
  p.mapper->SetInputData(p.poly);
  p.mapper->ScalarVisibilityOff();
  p.actor->SetMapper(p.mapper);
  p.actor->GetProperty()->SetColor(0.86, 0.80, 0.74);
  p.actor->GetProperty()->SetAmbient(0.25);
  p.actor->GetProperty()->SetDiffuse(0.8);
  p.actor->GetProperty()->SetSpecular(0.1);
  p.actor->GetProperty()->SetInterpolationToGouraud();
  p.label->SetInput(label.c_str());
  vtkTextProperty* tp = p.label->GetTextProperty();
  tp->SetFontSize(font);
  tp->SetBold(true);
  tp->SetFontFamilyToArial();
  tp->SetColor(rgb[0], rgb[1], rgb[2]);
  tp->SetJustificationToCentered();
  tp->SetVerticalJustificationToTop();
  p.label->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  p.label->GetPositionCoordinate()->SetValue(0.5, 0.97);
  p.ren->SetBackground(1.0, 1.0, 1.0);
  p.ren->SetViewport(x0, y0, x1, y1);
  p.ren->AddActor(p.actor);
  p.ren->AddViewProp(p.label);
}

/// A 2D polyline in the strip renderer's normalized viewport coordinates.
struct Line2D {
  vtkNew<vtkPoints> pts;
  vtkNew<vtkPolyData> poly;
  vtkNew<vtkCellArray> cells;
  vtkNew<vtkCoordinate> coord;
  vtkNew<vtkPolyDataMapper2D> mapper;
  vtkNew<vtkActor2D> actor;
  void init(const std::vector<std::pair<double, double>>& xy, const double rgb[3], float width, vtkRenderer* ren) {
    pts->SetNumberOfPoints(static_cast<vtkIdType>(xy.size()));
    std::vector<vtkIdType> ids(xy.size());
    for (size_t i = 0; i < xy.size(); ++i) {
      pts->SetPoint(static_cast<vtkIdType>(i), xy[i].first, xy[i].second, 0.0);
      ids[i] = static_cast<vtkIdType>(i);
    }
    cells->InsertNextCell(static_cast<vtkIdType>(ids.size()), ids.data());
    poly->SetPoints(pts);
    poly->SetLines(cells);
    coord->SetCoordinateSystemToNormalizedViewport();
    mapper->SetInputData(poly);
    mapper->SetTransformCoordinate(coord);
    actor->SetMapper(mapper);
    actor->GetProperty()->SetColor(rgb[0], rgb[1], rgb[2]);
    actor->GetProperty()->SetLineWidth(width);
    ren->AddActor2D(actor);
  }
};

vtkTextActor* add_text(vtkRenderer* ren, const std::string& s, double x, double y, int font, const double rgb[3],
                       int hjust, int vjust, bool bold = false) {
  vtkTextActor* t = vtkTextActor::New();
  t->SetInput(s.c_str());
  vtkTextProperty* tp = t->GetTextProperty();
  tp->SetFontSize(font);
  tp->SetFontFamilyToArial();
  tp->SetBold(bold);
  tp->SetColor(rgb[0], rgb[1], rgb[2]);
  tp->SetJustification(hjust);
  tp->SetVerticalJustification(vjust);
  t->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  t->GetPositionCoordinate()->SetValue(x, y);
  ren->AddViewProp(t);
  t->Delete();  // the renderer holds it
  return t;
}

std::string fmt(const char* f, double x) {
  char b[64];
  std::snprintf(b, sizeof b, f, x);
  return b;
}

/// The strip of lip-distance curves: plot area, both curves, labels, and the cursor.
struct Strip {
  vtkNew<vtkRenderer> ren;
  Line2D box, gt, pred, cursor;
  vtkTextActor* time = nullptr;
  double x0 = 0.07, x1 = 0.975, y0 = 0.2, y1 = 0.8;
  int64_t T = 1;

  double x_of(int64_t t) const { return T <= 1 ? x0 : x0 + (x1 - x0) * static_cast<double>(t) / static_cast<double>(T - 1); }

  void init(const SideBySideVideo& v, double height_frac, int font) {
    T = v.frames;
    ren->SetViewport(0.0, 0.0, 1.0, height_frac);
    ren->SetBackground(0.965, 0.965, 0.965);
    double lo = 1e300, hi = -1e300;
    for (const auto* c : {&v.curve_left, &v.curve_right})
      for (double x : *c) {
        lo = std::min(lo, x);
        hi = std::max(hi, x);
      }
    if (!(hi > lo)) {
      lo -= 1;
      hi += 1;
    }
    const double pad = 0.06 * (hi - lo);
    lo -= pad;
    hi += pad;
    auto curve = [&](const std::vector<double>& c) {
      std::vector<std::pair<double, double>> xy(c.size());
      for (size_t t = 0; t < c.size(); ++t) xy[t] = {x_of(static_cast<int64_t>(t)), y0 + (y1 - y0) * (c[t] - lo) / (hi - lo)};
      return xy;
    };
    const double grey[3] = {0.6, 0.6, 0.6};
    box.init({{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}, {x0, y0}}, grey, 1.0f, ren);
    gt.init(curve(v.curve_left), kRed, 2.0f, ren);
    pred.init(curve(v.curve_right), kBlue, 2.0f, ren);
    cursor.init({{x0, y0 - 0.05}, {x0, y1 + 0.05}}, kInk, 2.0f, ren);
    const int small = std::max(8, font * 3 / 4);
    add_text(ren, fmt("%.1f", hi - pad), x0 - 0.006, y1, small, kInk, VTK_TEXT_RIGHT, VTK_TEXT_CENTERED);
    add_text(ren, fmt("%.1f", lo + pad), x0 - 0.006, y0, small, kInk, VTK_TEXT_RIGHT, VTK_TEXT_CENTERED);
    add_text(ren, "lip distance (mm)", x0, y1 + 0.04, small, kInk, VTK_TEXT_LEFT, VTK_TEXT_BOTTOM, true);
    add_text(ren, "0 s", x0, y0 - 0.04, small, kInk, VTK_TEXT_LEFT, VTK_TEXT_TOP);
    add_text(ren, fmt("%.2f s", static_cast<double>(T - 1) / v.frames_fps), x1, y0 - 0.04, small, kInk, VTK_TEXT_RIGHT,
             VTK_TEXT_TOP);
    add_text(ren, v.left_label, 0.80, y1 + 0.04, small, kRed, VTK_TEXT_RIGHT, VTK_TEXT_BOTTOM, true);
    add_text(ren, v.right_label, 0.82, y1 + 0.04, small, kBlue, VTK_TEXT_LEFT, VTK_TEXT_BOTTOM, true);
    time = add_text(ren, "", 0.5, y1 + 0.04, small, kInk, VTK_TEXT_CENTERED, VTK_TEXT_BOTTOM);
  }

  void move_to(int64_t t, double fps) {
    const double x = x_of(t);
    cursor.pts->SetPoint(0, x, y0 - 0.05, 0.0);
    cursor.pts->SetPoint(1, x, y1 + 0.05, 0.0);
    cursor.pts->Modified();
    char b[96];
    std::snprintf(b, sizeof b, "t = %.2f s   (frame %lld of %lld)", static_cast<double>(t) / fps,
                  static_cast<long long>(t + 1), static_cast<long long>(T));
    time->SetInput(b);
  }
};

}  // namespace

void draw_video(const SideBySideVideo& v, const std::string& file, const std::vector<std::string>& codecs,
                bool (*cancelled)(), plugin::VideoOutput& out) {
  out = plugin::VideoOutput{};
  const int64_t V = v.vertices;
  const int64_t n_out = video_frame_count(v.frames, v.frames_fps, v.video_fps);
  VideoEncoder enc;
  out.codec = enc.open(file, codecs, v.width, v.height, v.video_fps);
  if (out.codec.empty()) return;  // the caller falls back
  if (!v.audio.empty()) {  // no audio at all: the caller says so
    const std::string why = enc.set_audio(v.audio.data(), v.audio.size(), v.sample_rate,
                                          static_cast<double>(n_out) / v.video_fps);
    if (!why.empty()) out.audio_note = "the audio could not be added (" + why + ")";
  }

  // Layout: the title line on top, the strip at the bottom, the panels between them.
  const int H = v.height;
  const int font = std::clamp(H * 22 / 640, 9, 48);
  const double title_frac = std::min(0.15, (static_cast<double>(font) * 1.9) / H);
  const bool strip_on = v.panels.curves;
  const double strip_frac = strip_on ? 0.24 : 0.0;
  const double py0 = strip_frac, py1 = 1.0 - title_frac;

  vtkNew<vtkCellArray> tris;
  tris->AllocateExact(static_cast<vtkIdType>(v.faces.size()), static_cast<vtkIdType>(v.faces.size() * 3));
  for (const auto& f : v.faces) {
    const vtkIdType ids[3] = {f[0], f[1], f[2]};
    tris->InsertNextCell(3, ids);
  }
  Mesh gt, pred;
  gt.init(V);
  pred.init(V);
  gt.set(v.left.data(), v.faces);
  pred.set(v.right.data(), v.faces);

  struct Choice {
    bool on;
    Mesh* mesh;
    std::string label;
    const double* rgb;
  };
  const Choice choices[3] = {{v.panels.gt, &gt, v.left_label, kRed},
                             {v.panels.pred, &pred, v.right_label, kBlue},
                             {v.panels.error, &pred, "error: " + v.right_label, kInk}};
  const int n_panels = static_cast<int>(v.panels.gt) + static_cast<int>(v.panels.pred) + static_cast<int>(v.panels.error);
  Panel panels[3];
  vtkNew<vtkRenderWindow> rw;
  rw->SetOffScreenRendering(1);
  rw->SetSize(v.width, v.height);
  rw->SetMultiSamples(0);

  vtkNew<vtkFloatArray> err;  // the error panel's scalars, one frame
  vtkNew<vtkLookupTable> lut;
  vtkNew<vtkScalarBarActor> bar;
  vtkCamera* cam = nullptr;
  std::vector<vtkRenderer*> mesh_renderers;
  int slot = 0;
  for (int i = 0; i < 3; ++i) {
    if (!choices[i].on) continue;
    const double x0 = static_cast<double>(slot) / n_panels, x1 = static_cast<double>(slot + 1) / n_panels;
    ++slot;
    Panel& p = panels[i];
    setup_panel(p, *choices[i].mesh, tris, choices[i].label, choices[i].rgb, x0, x1, py0, py1, font);
    if (i == 2) {
      err->SetName("error_mm");
      err->SetNumberOfValues(V);
      p.poly->GetPointData()->SetScalars(err);
      build_error_lut(lut, v.error_max);
      p.mapper->SetLookupTable(lut);
      p.mapper->SetScalarRange(0.0, v.error_max);
      p.mapper->SetScalarModeToUsePointData();
      p.mapper->ScalarVisibilityOn();
      p.actor->GetProperty()->SetAmbient(0.35);
      p.actor->GetProperty()->SetSpecular(0.0);
      bar->SetLookupTable(lut);
      bar->SetTitle("mm");
      bar->SetNumberOfLabels(3);
      bar->SetLabelFormat("%.1f");
      bar->SetBarRatio(0.3);
      bar->UnconstrainedFontSizeOn();
      for (vtkTextProperty* tp : {bar->GetTitleTextProperty(), bar->GetLabelTextProperty()}) {
        tp->SetColor(kInk[0], kInk[1], kInk[2]);
        tp->SetFontSize(std::max(8, font * 2 / 3));
        tp->SetBold(false);
        tp->SetItalic(false);
        tp->ShadowOff();
        tp->SetFontFamilyToArial();
      }
      bar->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
      bar->GetPositionCoordinate()->SetValue(0.86, 0.08);
      bar->SetWidth(0.13);
      bar->SetHeight(0.6);
      p.ren->AddActor2D(bar);
    }
    if (!cam) {
      cam = p.ren->GetActiveCamera();
    } else {
      p.ren->SetActiveCamera(cam);
    }
    rw->AddRenderer(p.ren);
    mesh_renderers.push_back(p.ren);
  }
  Strip strip;
  if (strip_on) {
    strip.init(v, strip_frac, font);
    rw->AddRenderer(strip.ren);
  }
  vtkNew<vtkRenderer> title;  // the title line, above the panels
  title->SetViewport(0, py1, 1, 1);
  title->SetBackground(1.0, 1.0, 1.0);
  title->InteractiveOff();
  add_text(title, v.title, 0.5, 0.45, font, kInk, VTK_TEXT_CENTERED, VTK_TEXT_CENTERED, true);
  rw->AddRenderer(title);

  // One camera for all panels, framed on the ground truth's first frame and the prediction's
  // (union of both bounds), front view as the heat map: FLAME looks along +z.
  double b[6], bl[6], br[6];
  panels[0].poly->SetPoints(gt.pts);  // bounds even when the panel is off
  panels[1].poly->SetPoints(pred.pts);
  panels[0].poly->SetPolys(tris);
  panels[1].poly->SetPolys(tris);
  panels[0].poly->GetBounds(bl);
  panels[1].poly->GetBounds(br);
  for (int k = 0; k < 6; k += 2) {
    b[k] = std::min(bl[k], br[k]);
    b[k + 1] = std::max(bl[k + 1], br[k + 1]);
  }
  cam->SetFocalPoint(0, 0, 0);
  cam->SetPosition(0, 0, 1);
  cam->SetViewUp(0, 1, 0);
  mesh_renderers.front()->ResetCamera(b);
  cam->Zoom(1.25);
  for (vtkRenderer* r : mesh_renderers) r->ResetCameraClippingRange(b);

  vtkNew<vtkUnsignedCharArray> pixels;
  int64_t shown = -1;
  for (int64_t k = 0; k < n_out; ++k) {
    // output frame k at k / video_fps seconds shows the data frame at or just before that time
    const int64_t t = std::min<int64_t>(
        v.frames - 1, static_cast<int64_t>(std::floor(static_cast<double>(k) * v.frames_fps / v.video_fps + 1e-9)));
    if (t != shown) {
      gt.set(v.left.data() + t * V * 3, v.faces);
      pred.set(v.right.data() + t * V * 3, v.faces);
      if (v.panels.error) {
        std::memcpy(err->GetPointer(0), v.errors.data() + t * V, static_cast<size_t>(V) * sizeof(float));
        err->Modified();
      }
      if (strip_on) strip.move_to(t, v.frames_fps);
      rw->Render();
      if (!rw->GetPixelData(0, 0, v.width - 1, v.height - 1, 0, pixels, 0) ||
          pixels->GetNumberOfValues() != static_cast<vtkIdType>(v.width) * v.height * 3)
        throw IOError(file, "cannot read the rendered frame back (" + std::to_string(v.width) + "x" +
                                std::to_string(v.height) + ")");
      shown = t;
      ++out.rendered;
    }
    enc.add_frame(pixels->GetPointer(0));
    ++out.frames;
    if (cancelled && cancelled()) throw Cancelled{};
  }
  enc.finish();
  out.audio = !v.audio.empty() && out.audio_note.empty();
  out.audio_seconds = enc.audio_seconds();
}

}  // namespace lipbench::reports::detail
