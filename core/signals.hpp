#pragma once
/// \file signals.hpp
/// Interrupts (SIGINT/SIGTERM): a flag that long loops poll, and the cleanup of a second signal,
/// which exits at once and removes the temporary files and folders registered here first
/// (docs/ARCHITECTURE.md "Reliability rules"; docs/RELIABILITY.md).
///
///   install_interrupt_handlers();          // once, in main()
///   for (...) { check_interrupted(); ... } // throws Interrupted after Ctrl-C
#include <string>

namespace lipbench {

/// Registers a temporary file (AtomicFile's, core/atomic_file.hpp) for removal by a second signal.
/// Returns its slot, or -1 when the path is 4096 bytes or longer or 256 files are registered
/// (then it is left behind on a second signal). Thread-safe.
int register_temp_file(const std::string& path);
void unregister_temp_file(const std::string& path);

/// Registers a temporary output folder (e.g. `<out>.tmp-<pid>`): a second SIGINT/SIGTERM, which
/// exits at once, removes it with everything in it (up to 16 levels deep). Paths longer than
/// 4095 bytes, or more than 16 folders at once, are not registered (then left behind, as before).
void register_temp_dir(const std::string& path);
void unregister_temp_dir(const std::string& path);

/// Installs SIGINT/SIGTERM handlers that set a flag and remove registered temp files, and ignores
/// SIGXFSZ, so that a file-size limit (RLIMIT_FSIZE) shows as an EFBIG write error (exit 2 naming
/// the file) instead of killing the process.
void install_interrupt_handlers();
/// True once SIGINT/SIGTERM arrived.
bool interrupted() noexcept;
/// \throw Interrupted when a signal arrived; call it in long loops.
void check_interrupted();
/// Sets the flag check_interrupted() reads, without the cleanup or the exit on a second signal
/// of install_interrupt_handlers(): for hosts with their own signal handling (the Python module
/// maps Ctrl-C to KeyboardInterrupt and must not exit the interpreter). Async-signal-safe.
void request_interrupt() noexcept;
/// Clears the flag (after the host has reported the interrupt), so the next call runs.
void clear_interrupt() noexcept;

}  // namespace lipbench
