// The main of every test executable: Catch2's, and a test case that ran no assertion (no CHECK,
// REQUIRE, ...) fails the run, naming it (Catch2 2.13 takes one --warn at a time, and ctest passes
// --warn NoTests, tests/CMakeLists.txt). A test that skipped itself (LIPBENCH_SKIP) runs none either:
// ctest reports it as skipped through its SKIP_REGULAR_EXPRESSION, not as failed.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>
#include <cstdio>
#include <string>
#include <vector>

namespace {

std::vector<std::string>& without_assertions() {
  static std::vector<std::string> names;
  return names;
}

struct NoAssertionListener : Catch::TestEventListenerBase {
  using TestEventListenerBase::TestEventListenerBase;
  void testCaseEnded(const Catch::TestCaseStats& stats) override {
    if (stats.totals.assertions.total() == 0) without_assertions().push_back(stats.testInfo.name);
  }
};

}  // namespace

CATCH_REGISTER_LISTENER(NoAssertionListener)

int main(int argc, char* argv[]) {
  const int rc = Catch::Session().run(argc, argv);
  if (rc != 0 || without_assertions().empty()) return rc;
  for (const std::string& name : without_assertions())
    std::fprintf(stderr, "test case \"%s\" ran no assertion: it checked nothing\n", name.c_str());
  return 1;
}
