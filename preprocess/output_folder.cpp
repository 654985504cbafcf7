#include "preprocess/output_folder.hpp"

#include <unistd.h>

#include "core/error.hpp"
#include "core/signals.hpp"

namespace lipbench::preprocess {
namespace fs = std::filesystem;

void refuse_nonempty_output(const std::string& out_s, bool force) {
  const fs::path out(out_s);
  std::error_code ec;
  if (!force && fs::exists(out, ec) && (!fs::is_directory(out, ec) || !fs::is_empty(out, ec)))
    throw InputError(out_s, "exists and is not empty (use " + option_ref("force") + " to replace it)");
}

void create_temp_tree(const TempDir& tmp, std::initializer_list<const char*> subdirs) {
  std::error_code ec;
  fs::remove_all(tmp.path, ec);
  fs::create_directories(tmp.path, ec);
  if (ec) throw IOError(tmp.path.string(), "cannot create folder: " + ec.message());
  for (const char* sub : subdirs) {
    fs::create_directories(tmp.path / sub, ec);
    if (ec) throw IOError((tmp.path / sub).string(), "cannot create folder: " + ec.message());
  }
}

void move_folder_into_place(TempDir& tmp, const std::string& out_s, bool force) {
  const fs::path out(out_s);
  std::error_code ec;
  fs::path old;
  if (fs::exists(out, ec)) {
    if (fs::is_directory(out, ec) && fs::is_empty(out, ec)) {
      fs::remove(out, ec);
    } else if (force) {
      old = fs::path(out_s + ".old-" + std::to_string(::getpid()));
      fs::remove_all(old, ec);
      fs::rename(out, old, ec);
      if (ec) throw IOError(out_s, "cannot move the existing folder aside: " + ec.message());
    } else {
      throw InputError(out_s, "exists and is not empty (use " + option_ref("force") + " to replace it)");
    }
  }
  fs::rename(tmp.path, out, ec);
  if (ec) {
    if (!old.empty()) fs::rename(old, out, ec);
    throw IOError(out_s, "cannot move the output into place: " + ec.message());
  }
  tmp.keep = true;
  unregister_temp_dir(tmp.path.string());  // the name is gone: nothing for a second signal to remove
  if (!old.empty()) fs::remove_all(old, ec);
}

}  // namespace lipbench::preprocess
