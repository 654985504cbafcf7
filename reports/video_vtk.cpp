// The VTK + OpenCV half of video.hpp, built into the rendering plugin (render_plugin.hpp):
// both meshes in one offscreen window (left and right viewport, one shared camera), each frame
// grabbed and handed to cv::VideoWriter.
#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataNormals.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkWindowToImageFilter.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>

#include "core/error.hpp"
#include "reports/render_plugin.hpp"

namespace lipbench::reports::detail {
namespace {

void set_frame(vtkPoints* pts, const float* x, int64_t V) {
  for (int64_t v = 0; v < V; ++v) pts->SetPoint(v, x[3 * v], x[3 * v + 1], x[3 * v + 2]);
  pts->Modified();
}

struct Side {
  vtkNew<vtkPoints> pts;
  vtkNew<vtkPolyData> mesh;
  vtkNew<vtkPolyDataNormals> normals;
  vtkNew<vtkPolyDataMapper> mapper;
  vtkNew<vtkActor> actor;
  vtkNew<vtkTextActor> label;
  vtkNew<vtkRenderer> ren;
};

void setup_side(Side& s, vtkCellArray* tris, int64_t V, const std::string& label, const double rgb[3], double x0,
                double x1) {
  s.pts->SetNumberOfPoints(V);
  s.mesh->SetPoints(s.pts);
  s.mesh->SetPolys(tris);
  s.normals->SetInputData(s.mesh);
  s.normals->SplittingOff();
  s.normals->ConsistencyOn();
  s.mapper->SetInputConnection(s.normals->GetOutputPort());
  s.mapper->ScalarVisibilityOff();
  s.actor->SetMapper(s.mapper);
  s.actor->GetProperty()->SetColor(0.86, 0.80, 0.74);
  s.actor->GetProperty()->SetAmbient(0.25);
  s.actor->GetProperty()->SetDiffuse(0.8);
  s.actor->GetProperty()->SetSpecular(0.1);
  s.actor->GetProperty()->SetInterpolationToGouraud();
  s.label->SetInput(label.c_str());
  vtkTextProperty* tp = s.label->GetTextProperty();
  tp->SetFontSize(26);
  tp->SetBold(true);
  tp->SetFontFamilyToArial();
  tp->SetColor(rgb[0], rgb[1], rgb[2]);
  tp->SetJustificationToCentered();
  tp->SetVerticalJustificationToTop();
  s.label->GetPositionCoordinate()->SetCoordinateSystemToNormalizedViewport();
  s.label->GetPositionCoordinate()->SetValue(0.5, 0.96);
  s.ren->SetBackground(1.0, 1.0, 1.0);
  s.ren->SetViewport(x0, 0.0, x1, 1.0);
  s.ren->AddActor(s.actor);
  s.ren->AddViewProp(s.label);
}

}  // namespace

void draw_video(const SideBySideVideo& v, const std::string& file, const std::vector<std::string>& codecs,
                bool (*cancelled)(), std::string& used, int64_t& frames) {
  used.clear();
  frames = 0;
  const int64_t V = v.vertices;
  cv::VideoWriter writer;
  for (const std::string& c : codecs) {
    if (c.size() != 4) continue;
    if (writer.open(file, cv::CAP_FFMPEG, cv::VideoWriter::fourcc(c[0], c[1], c[2], c[3]), v.video_fps,
                    cv::Size(v.width, v.height))) {
      used = c;
      break;
    }
  }
  if (used.empty()) return;  // the caller falls back

  vtkNew<vtkCellArray> tris;
  for (const auto& f : v.faces) {
    const vtkIdType ids[3] = {f[0], f[1], f[2]};
    tris->InsertNextCell(3, ids);
  }
  const double red[3] = {214 / 255.0, 39 / 255.0, 40 / 255.0}, blue[3] = {31 / 255.0, 119 / 255.0, 180 / 255.0};
  Side left, right;
  setup_side(left, tris, V, v.left_label, red, 0.0, 0.5);
  setup_side(right, tris, V, v.right_label, blue, 0.5, 1.0);
  vtkNew<vtkTextActor> caption;  // sequence and time, bottom centre of the whole window
  caption->GetTextProperty()->SetFontSize(20);
  caption->GetTextProperty()->SetFontFamilyToArial();
  caption->GetTextProperty()->SetColor(0.1, 0.1, 0.1);
  caption->GetTextProperty()->SetJustificationToCentered();
  caption->GetPositionCoordinate()->SetCoordinateSystemToNormalizedDisplay();
  caption->GetPositionCoordinate()->SetValue(0.5, 0.025);
  vtkNew<vtkRenderer> overlay;  // full-window layer on top for the caption
  overlay->SetViewport(0, 0, 1, 1);
  overlay->SetLayer(1);
  overlay->InteractiveOff();
  overlay->AddViewProp(caption);

  vtkNew<vtkRenderWindow> rw;
  rw->SetOffScreenRendering(1);
  rw->SetSize(v.width, v.height);
  rw->SetMultiSamples(8);
  rw->SetNumberOfLayers(2);
  rw->AddRenderer(left.ren);
  rw->AddRenderer(right.ren);
  rw->AddRenderer(overlay);

  // One camera for both halves, framed on the ground truth's first frame and the prediction's
  // (union of both bounds), front view as the heat map: FLAME looks along +z.
  set_frame(left.pts, v.left.data(), V);
  set_frame(right.pts, v.right.data(), V);
  double b[6], bl[6], br[6];
  left.mesh->GetBounds(bl);
  right.mesh->GetBounds(br);
  for (int k = 0; k < 6; k += 2) {
    b[k] = std::min(bl[k], br[k]);
    b[k + 1] = std::max(bl[k + 1], br[k + 1]);
  }
  vtkCamera* cam = left.ren->GetActiveCamera();
  cam->SetFocalPoint(0, 0, 0);
  cam->SetPosition(0, 0, 1);
  cam->SetViewUp(0, 1, 0);
  left.ren->ResetCamera(b);
  cam->Zoom(1.15);
  right.ren->SetActiveCamera(cam);
  left.ren->ResetCameraClippingRange(b);
  right.ren->ResetCameraClippingRange(b);

  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(rw);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  cv::Mat bgr(v.height, v.width, CV_8UC3);
  const int64_t n_out = std::max<int64_t>(
      1, static_cast<int64_t>(std::ceil(static_cast<double>(v.frames) * v.video_fps / v.frames_fps - 1e-9)));
  int64_t shown = -1;
  char text[512];
  for (int64_t k = 0; k < n_out; ++k) {
    // output frame k at k / video_fps seconds shows the data frame at or just before that time
    const int64_t t = std::min<int64_t>(
        v.frames - 1, static_cast<int64_t>(std::floor(static_cast<double>(k) * v.frames_fps / v.video_fps + 1e-9)));
    if (t != shown) {
      set_frame(left.pts, v.left.data() + t * V * 3, V);
      set_frame(right.pts, v.right.data() + t * V * 3, V);
      shown = t;
    }
    std::snprintf(text, sizeof text, "%s    t = %.2f s (frame %lld of %lld)", v.title.c_str(),
                  static_cast<double>(t) / v.frames_fps, static_cast<long long>(t + 1), static_cast<long long>(v.frames));
    caption->SetInput(text);
    rw->Render();
    grab->Modified();
    grab->Update();
    vtkImageData* img = grab->GetOutput();
    int dims[3];
    img->GetDimensions(dims);
    if (dims[0] != v.width || dims[1] != v.height)
      throw IOError(file, "rendered frame is " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) +
                              ", expected " + std::to_string(v.width) + "x" + std::to_string(v.height));
    auto* rgb = static_cast<const unsigned char*>(img->GetScalarPointer());
    for (int y = 0; y < v.height; ++y) {  // VTK rows go bottom-up, RGB; OpenCV top-down, BGR
      const unsigned char* src = rgb + static_cast<size_t>(v.height - 1 - y) * static_cast<size_t>(v.width) * 3;
      unsigned char* dst = bgr.ptr<unsigned char>(y);
      for (int x = 0; x < v.width; ++x) {
        dst[3 * x] = src[3 * x + 2];
        dst[3 * x + 1] = src[3 * x + 1];
        dst[3 * x + 2] = src[3 * x];
      }
    }
    writer.write(bgr);
    ++frames;
    if (cancelled && cancelled()) throw Cancelled{};
  }
  writer.release();
}

}  // namespace lipbench::reports::detail
