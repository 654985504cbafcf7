#pragma once
// The error colour map of the rendering plugin, shared by `plot heatmap` (heatmap_vtk.cpp) and the
// video's heat-map panel (video_vtk.cpp): blue (0 mm) → red (vmax), 256 colours, in HSV.
#include <vtkLookupTable.h>

namespace lipbench::reports::detail {

inline void build_error_lut(vtkLookupTable* lut, double vmax) {
  lut->SetHueRange(0.667, 0.0);  // blue (0 mm) → red (max)
  lut->SetSaturationRange(0.85, 0.85);
  lut->SetValueRange(0.95, 0.95);
  lut->SetNumberOfTableValues(256);
  lut->SetTableRange(0.0, vmax);
  lut->Build();
}

}  // namespace lipbench::reports::detail
