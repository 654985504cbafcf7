// lipbench — offline dataset and evaluation toolkit for speech-driven 3D facial animation.
#include <cstdio>
#include <exception>
#include <filesystem>
#include <new>
#include <string>

#include "cli/commands.hpp"
#include "cli/option_names.hpp"
#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "core/signals.hpp"
#include "core/version.hpp"

namespace lipbench::cli {
int g_exit_code = 0;
std::string g_command_line;
}  // namespace lipbench::cli

namespace {

/// "PATH[ and PATH2]: REASON (OPERATION)" from std::filesystem's "filesystem error: OPERATION: REASON [PATH] [PATH2]".
std::string filesystem_error_line(const std::filesystem::filesystem_error& e) {
  std::string paths = e.path1().string();
  if (!e.path2().empty()) paths += " and " + e.path2().string();
  std::string what = e.what(), op;
  const std::string prefix = "filesystem error: ";
  if (what.rfind(prefix, 0) == 0) what = what.substr(prefix.size());
  const size_t colon = what.find(": ");
  if (colon != std::string::npos) op = what.substr(0, colon);
  std::string line = paths.empty() ? std::string() : paths + ": ";
  line += e.code().message();
  if (!op.empty()) line += " (" + op + ")";
  return line;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace lipbench;
  for (int i = 0; i < argc; ++i) {
    if (i) cli::g_command_line += ' ';
    cli::g_command_line += argv[i];
  }
  install_interrupt_handlers();
  CLI::App app{"lipbench " + std::string(kVersion) +
               " — datasets and evaluation for speech-driven 3D facial animation"};
  app.set_version_flag("--version", std::string(kVersion));
  app.require_subcommand(1);
  cli::add_inspect(app);
  cli::add_eval(app);
  cli::add_synth(app);
  cli::add_preprocess(app);
  cli::add_pack(app);
  cli::add_baseline(app);
  cli::add_leaderboard(app);
  cli::add_plot(app);
  cli::add_report(app);
  cli::add_compare(app);
  cli::add_run(app);
  cli::add_adapt(app);
  cli::add_ablate(app);
  cli::add_merge(app);
  cli::learn_flags(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "lipbench: %s (see --help)\n", e.what());
    return 2;
  } catch (const Interrupted&) {
    std::fprintf(stderr, "lipbench: interrupted; no partial output was left\n");
    return 130;
  } catch (const Error& e) {
    std::fprintf(stderr, "lipbench: %s\n", cli::error_line(e).c_str());
    return 2;
  } catch (const std::filesystem::filesystem_error& e) {
    // A folder that cannot be created or listed is the user's (a file in the way, no permission),
    // not lipbench's: one line naming the path, exit 2, as every other input or output problem.
    std::fprintf(stderr, "lipbench: %s\n", filesystem_error_line(e).c_str());
    return 2;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "lipbench: out of memory\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lipbench: internal error: %s\n", e.what());
    return 3;
  }
  return cli::g_exit_code;
}
