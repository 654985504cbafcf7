#pragma once
// Internal helpers of the VTK renderers (not part of the public API).
#include <filesystem>
#include <string>

#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkRenderWindow.h>
#include <vtkWindowToImageFilter.h>

#include "core/error.hpp"

namespace lipbench::reports::detail {

/// VTK writers report failures through error codes and log lines, not exceptions: check that
/// `temp` exists and is non-empty. \throw IOError naming `final_path`
inline void check_written(const std::string& temp, const std::string& final_path, unsigned long vtk_error_code) {
  std::error_code ec;
  auto size = std::filesystem::file_size(temp, ec);
  if (vtk_error_code != 0 || ec || size == 0)
    throw IOError(final_path, "could not write the image (VTK error code " + std::to_string(vtk_error_code) + ")");
}

/// Grabs the rendered window (back buffer, RGB) into the PNG at `temp_path` (the caller's
/// temporary file, committed by the caller) and checks it. \throw IOError naming `png_path`
inline void write_window_png(vtkRenderWindow* rw, const std::string& temp_path, const std::string& png_path) {
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(rw);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->Update();
  vtkNew<vtkPNGWriter> w;
  w->SetFileName(temp_path.c_str());
  w->SetInputConnection(grab->GetOutputPort());
  w->Write();
  check_written(temp_path, png_path, w->GetErrorCode());
}

}  // namespace lipbench::reports::detail
