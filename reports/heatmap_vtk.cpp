// The VTK half of heatmap.hpp, built into the rendering plugin (render_plugin.hpp).
#include "reports/heatmap.hpp"

#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkDoubleArray.h>
#include <vtkLookupTable.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataNormals.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkWindowToImageFilter.h>

#include <algorithm>
#include <cmath>

#include "core/error.hpp"
#include "reports/error_colours_vtk.hpp"
#include "reports/render_plugin.hpp"
#include "reports/render_util.hpp"

namespace lipbench::reports::detail {

void draw_heatmap(const Heatmap& h, const plugin::Target& png) {
  const int64_t V = static_cast<int64_t>(h.positions.size() / 3);
  const double vmax = h.range_max;
  vtkNew<vtkPoints> pts;
  pts->SetNumberOfPoints(V);
  for (int64_t v = 0; v < V; ++v)
    pts->SetPoint(v, h.positions[3 * v], h.positions[3 * v + 1], h.positions[3 * v + 2]);
  vtkNew<vtkCellArray> tris;
  for (size_t f = 0; f < h.faces.size(); ++f) {
    vtkIdType ids[3];
    for (int k = 0; k < 3; ++k) {
      ids[k] = h.faces[f][static_cast<size_t>(k)];  // checked by render_heatmap
    }
    tris->InsertNextCell(3, ids);
  }
  vtkNew<vtkDoubleArray> sc;
  sc->SetName("error_mm");
  sc->SetNumberOfValues(V);
  for (int64_t v = 0; v < V; ++v) sc->SetValue(v, h.values[static_cast<size_t>(v)]);
  vtkNew<vtkPolyData> mesh;
  mesh->SetPoints(pts);
  mesh->SetPolys(tris);
  mesh->GetPointData()->SetScalars(sc);

  vtkNew<vtkPolyDataNormals> normals;  // smooth shading
  normals->SetInputData(mesh);
  normals->SplittingOff();
  normals->ConsistencyOn();

  vtkNew<vtkLookupTable> lut;
  build_error_lut(lut, vmax);  // error_colours_vtk.hpp, shared with the video's heat-map panel

  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputConnection(normals->GetOutputPort());
  mapper->SetLookupTable(lut);
  mapper->SetScalarRange(0.0, vmax);
  mapper->SetScalarModeToUsePointData();
  mapper->ScalarVisibilityOn();
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  actor->GetProperty()->SetInterpolationToGouraud();
  actor->GetProperty()->SetSpecular(0.1);
  // some ambient light so that creases and inconsistently oriented faces never render black
  actor->GetProperty()->SetAmbient(0.3);
  actor->GetProperty()->SetDiffuse(0.75);

  vtkNew<vtkScalarBarActor> bar;
  bar->SetLookupTable(lut);
  bar->SetTitle(h.bar_title.c_str());
  bar->SetNumberOfLabels(6);
  bar->SetLabelFormat("%.2f");
  bar->SetOrientationToVertical();
  bar->UnconstrainedFontSizeOn();
  bar->SetMaximumWidthInPixels(170);
  bar->SetPosition(0.80, 0.12);
  bar->SetWidth(0.17);
  bar->SetHeight(0.72);
  for (vtkTextProperty* p : {bar->GetTitleTextProperty(), bar->GetLabelTextProperty()}) {
    p->SetColor(0.1, 0.1, 0.1);
    p->SetFontFamilyToArial();
    p->ShadowOff();
    p->ItalicOff();
  }
  bar->GetTitleTextProperty()->SetFontSize(20);
  bar->GetTitleTextProperty()->BoldOn();
  bar->GetLabelTextProperty()->SetFontSize(17);
  bar->GetLabelTextProperty()->BoldOff();

  vtkNew<vtkTextActor> title;
  title->SetInput(h.title.c_str());
  title->GetTextProperty()->SetFontSize(22);
  title->GetTextProperty()->SetColor(0.1, 0.1, 0.1);
  title->GetTextProperty()->SetFontFamilyToArial();
  title->GetTextProperty()->BoldOn();
  title->GetTextProperty()->SetJustificationToCentered();
  title->GetTextProperty()->SetVerticalJustificationToTop();
  title->GetPositionCoordinate()->SetCoordinateSystemToNormalizedDisplay();
  title->GetPositionCoordinate()->SetValue(0.5, 0.97);

  vtkNew<vtkRenderer> ren;
  ren->SetBackground(1.0, 1.0, 1.0);
  ren->AddActor(actor);
  ren->AddViewProp(bar);
  ren->AddViewProp(title);
  // The face occupies the left ~78 % of the window; the colour bar the right.
  ren->SetViewport(0.0, 0.0, 1.0, 1.0);

  vtkNew<vtkRenderWindow> rw;
  rw->SetOffScreenRendering(1);
  rw->SetSize(h.width, h.height);
  rw->SetMultiSamples(8);
  rw->AddRenderer(ren);

  vtkCamera* cam = ren->GetActiveCamera();
  cam->SetFocalPoint(0, 0, 0);
  cam->SetPosition(0, 0, 1);  // FLAME looks along +z: camera in front of the face
  cam->SetViewUp(0, 1, 0);
  ren->ResetCamera();
  cam->Zoom(1.25);
  // shift the face left so that it does not sit under the colour bar
  double fp[3], pos[3];
  cam->GetFocalPoint(fp);
  cam->GetPosition(pos);
  double b[6];
  mesh->GetBounds(b);
  const double shift = 0.12 * (b[1] - b[0]);
  cam->SetFocalPoint(fp[0] + shift, fp[1], fp[2]);
  cam->SetPosition(pos[0] + shift, pos[1], pos[2]);
  ren->ResetCameraClippingRange();

  rw->Render();
  write_window_png(rw, png.temp, png.final_path);
}

}  // namespace lipbench::reports::detail
