// The entry point of liblipbench_render.so (see render_plugin.hpp): built with hidden visibility,
// this is the only symbol it exports.
#include "reports/render_plugin.hpp"

#include <vtkLogger.h>
#include <vtkObject.h>
#include <vtkOutputWindow.h>

#include <exception>
#include <new>

#include "core/error.hpp"
#include "reports/headless.hpp"

namespace lipbench::reports::plugin {
namespace {

template <class F>
void guarded(Failure& fail, F&& f) noexcept {
  fail = Failure{};
  try {
    f();
  } catch (const detail::Cancelled&) {
    fail = {6, "", "interrupted"};
  } catch (const DisplayError& e) {
    fail = {4, e.file(), e.marked_reason()};
  } catch (const FormatError& e) {
    fail = {2, e.file(), e.marked_reason()};
  } catch (const OptionError& e) {
    fail = {7, e.file(), e.marked_reason()};
  } catch (const InputError& e) {
    fail = {1, e.file(), e.marked_reason()};
  } catch (const IOError& e) {
    fail = {3, e.file(), e.marked_reason()};
  } catch (const Error& e) {
    fail = {5, e.file(), e.marked_reason()};
  } catch (const std::bad_alloc&) {
    fail = {5, "", "out of memory while rendering"};
  } catch (const std::exception& e) {
    fail = {5, "", std::string("rendering failed: ") + e.what()};
  } catch (...) {
    fail = {5, "", "rendering failed (unknown error)"};
  }
}

/// VTK reports through its own log (coloured vtkLogger lines on stderr, some of them false: a
/// writer that cannot open its file also says "Ran out of disk space"). The plugin never lets
/// them reach the user: every failure is detected from the results (writer error codes, the
/// files written) and becomes lipbench's one line. Called once, when the plugin is loaded.
void silence_vtk() {
  vtkObject::GlobalWarningDisplayOff();                        // vtkErrorMacro / vtkWarningMacro
  vtkOutputWindow::GetInstance()->SetDisplayModeToNever();     // anything else sent to the output window
  vtkLogger::SetStderrVerbosity(vtkLogger::VERBOSITY_OFF);     // vtkLog(...) lines
}

void line_chart(const LineChart& chart, const std::vector<Target>& outs, Failure& fail) {
  guarded(fail, [&] { detail::draw_line_chart(chart, outs); });
}

void heatmap(const Heatmap& h, const Target& png, Failure& fail) {
  guarded(fail, [&] { detail::draw_heatmap(h, png); });
}

void video(const SideBySideVideo& v, const std::string& file, const std::vector<std::string>& codecs,
           bool (*cancelled)(), VideoOutput& out, Failure& fail) {
  guarded(fail, [&] { detail::draw_video(v, file, codecs, cancelled, out); });
}

}  // namespace
}  // namespace lipbench::reports::plugin

extern "C" __attribute__((visibility("default"))) const lipbench::reports::plugin::Api* lipbench_render_plugin_api() {
  static const lipbench::reports::plugin::Api api = [] {
    lipbench::reports::plugin::silence_vtk();
    lipbench::reports::plugin::Api a;
    a.draw_line_chart = lipbench::reports::plugin::line_chart;
    a.draw_heatmap = lipbench::reports::plugin::heatmap;
    a.draw_video = lipbench::reports::plugin::video;
    return a;
  }();
  return &api;
}
