// What fresh memory costs on this machine (bench/RESULTS.md, "Machine notes"): first touch of
// 256 MiB of anonymous memory with 4 KiB pages and with transparent huge pages (MADV_HUGEPAGE),
// a second pass over the same memory, and the first and second read of a memory-mapped file
// already in the page cache (e.g. a model: MADV_POPULATE_READ, then a NaN scan), with how much of
// the mapping the kernel mapped in 2 MiB pages (FilePmdMapped: the file's page-cache folios).
//   g++ -O2 -pthread -o /tmp/first_touch bench/first_touch.cpp && /tmp/first_touch [FILE...]
// To compare folio sizes: `dd if=M of=/tmp/a bs=4M` leaves 2 MiB folios, `cp M /tmp/b` 4 KiB ones.
#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>
#include <thread>

namespace {
double ms_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}
uint32_t scan(const uint32_t* p, size_t n) {
  uint32_t bad = 0;
  for (size_t i = 0; i < n; ++i) bad |= (p[i] & 0x7f800000u) == 0x7f800000u ? 1u : 0u;
  return bad;
}
// The file scans use two threads, each on one half, as the runner's NaN check does with 2 threads.
uint32_t scan2(const uint32_t* p, size_t n) {
  uint32_t first = 0;
  std::thread t([&] { first = scan(p, n / 2); });
  const uint32_t second = scan(p + n / 2, n - n / 2);
  t.join();
  return first | second;
}
}  // namespace

int main(int argc, char** argv) {
  const size_t n = size_t(256) << 20;
  for (int huge = 0; huge < 2; ++huge) {
    auto t = std::chrono::steady_clock::now();
    void* p = mmap(nullptr, n, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) return 1;
    if (huge) madvise(p, n, MADV_HUGEPAGE);
    std::memset(p, 1, n);
    const double first = ms_since(t);
    t = std::chrono::steady_clock::now();
    std::memset(p, 2, n);
    const double second = ms_since(t);
    std::printf("anonymous 256 MiB, %s: first touch %.0f ms (%.1f us per 4 KiB), second pass %.0f ms\n",
                huge ? "MADV_HUGEPAGE" : "4 KiB pages", first, first * 1000 / (n / 4096.0), second);
    munmap(p, n);
  }
  for (int a = 1; a < argc; ++a) {
    int fd = open(argv[a], O_RDONLY);
    struct stat st {};
    if (fd < 0 || fstat(fd, &st) != 0) return 1;
    const size_t len = static_cast<size_t>(st.st_size);
    auto t = std::chrono::steady_clock::now();
    auto* p = static_cast<const uint32_t*>(mmap(nullptr, len, PROT_READ, MAP_PRIVATE, fd, 0));
    madvise(const_cast<uint32_t*>(p), len, MADV_POPULATE_READ);
    const double pop = ms_since(t);
    t = std::chrono::steady_clock::now();
    uint32_t b = scan2(p, len / 4);
    const double s1 = ms_since(t);
    t = std::chrono::steady_clock::now();
    b |= scan2(p, len / 4);
    const double s2 = ms_since(t);
    std::string pmd = "?";
    char head[32];
    std::snprintf(head, sizeof head, "%lx-", static_cast<unsigned long>(reinterpret_cast<uintptr_t>(p)));
    std::ifstream maps("/proc/self/smaps");
    bool in = false;
    for (std::string line; std::getline(maps, line);) {
      if (line.rfind(head, 0) == 0) in = true;
      else if (in && line.rfind("FilePmdMapped:", 0) == 0) {
        pmd = line.substr(14);
        break;
      }
    }
    std::printf("mapped file %s, %zu MB (page cache): populate %.0f ms, first scan %.0f ms, second scan %.0f ms; "
                "in 2 MiB pages:%s%s\n",
                argv[a], len >> 20, pop, s1, s2, pmd.c_str(), b ? " (non-finite found)" : "");
    munmap(const_cast<uint32_t*>(p), len);
    close(fd);
  }
  return 0;
}
