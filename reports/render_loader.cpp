// lipbench's side of the rendering plugin (render_plugin.hpp): finds and loads
// liblipbench_render.so on first use.
#include <dlfcn.h>
#include <limits.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <vector>

#include "core/error.hpp"
#include "reports/headless.hpp"
#include "reports/render_plugin.hpp"

namespace lipbench::reports {

bool renderer_built() noexcept {
#ifdef LIPBENCH_NO_RENDERER
  return false;
#else
  return true;
#endif
}

void require_renderer(const std::string& command) {
  if (!renderer_built())
    throw InputError(command,
                     "this build of lipbench has no renderer (configured with -DLIPBENCH_RENDER=OFF); to draw, "
                     "reconfigure with -DLIPBENCH_RENDER=ON (needs VTK, MPI and OpenCV) and rebuild");
}

}  // namespace lipbench::reports

namespace lipbench::reports::plugin {
namespace {

std::string exe_dir() {
  char buf[PATH_MAX];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return "";
  return std::filesystem::path(std::string(buf, static_cast<size_t>(n))).parent_path().string();
}

std::vector<std::string> candidates() {
  if (const char* env = std::getenv("LIPBENCH_RENDER_PLUGIN"); env && *env) return {env};
  std::vector<std::string> c;
  const std::string dir = exe_dir();
  if (!dir.empty()) {
    c.push_back(dir + "/../lib/" + kFileName);
    c.push_back(dir + "/" + kFileName);
  }
#ifdef LIPBENCH_RENDER_PLUGIN_BUILD_PATH
  c.push_back(LIPBENCH_RENDER_PLUGIN_BUILD_PATH);
#endif
  return c;
}

const Api* load(std::string& error) {
  std::string tried;
  for (const std::string& path : candidates()) {
    tried += (tried.empty() ? "" : ", ") + path;
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) continue;
    void* h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) {
      const char* e = ::dlerror();
      error = path + ": cannot load the rendering plugin: " + (e ? e : "dlopen failed");
      return nullptr;
    }
    auto entry = reinterpret_cast<EntryPoint>(::dlsym(h, kEntryPoint));
    const Api* a = entry ? entry() : nullptr;
    if (!a || a->abi_version != kAbiVersion || a->sizeof_line_chart != sizeof(LineChart) ||
        a->sizeof_heatmap != sizeof(Heatmap) || a->sizeof_video != sizeof(SideBySideVideo) || !a->draw_line_chart ||
        !a->draw_heatmap || !a->draw_video) {
      error = path + ": not a rendering plugin of this lipbench build (rebuild it with the lipbench binary)";
      return nullptr;  // left loaded: unloading a half-initialised VTK is not safe
    }
    return a;
  }
  error = std::string(kFileName) + ": rendering plugin not found (tried " + tried +
          "); plot, report and video need it: build it (cmake --build <build> --target lipbench_render_plugin) "
          "or point LIPBENCH_RENDER_PLUGIN at it";
  return nullptr;
}

}  // namespace

const Api& api() {
#ifdef LIPBENCH_NO_RENDERER
  require_renderer("renderer");
#endif
  static std::once_flag once;
  static const Api* loaded = nullptr;
  static std::string error;
  std::call_once(once, [] { loaded = load(error); });
  if (!loaded) {
    // "file: reason" with the file first, as every lipbench error.
    const size_t colon = error.find(": ");
    throw InputError(error.substr(0, colon), colon == std::string::npos ? error : error.substr(colon + 2));
  }
  return *loaded;
}

void rethrow(const Failure& f) {
  switch (f.kind) {
    case 0: return;
    case 1: throw InputError(f.file, f.reason);
    case 2: throw FormatError(f.file, f.reason);
    case 3: throw IOError(f.file, f.reason);
    case 4: throw DisplayError(f.file, f.reason);
    case 6: throw Interrupted();
    case 7: throw OptionError(f.file, f.reason);
    default: throw Error(f.file, f.reason);
  }
}

}  // namespace lipbench::reports::plugin
