#include <catch2/catch.hpp>
#include <filesystem>
#include <fstream>

#include "core/atomic_file.hpp"
#include "core/error.hpp"
#include "test_util.hpp"

using namespace lipbench;

TEST_CASE("AtomicFile leaves nothing behind unless committed", "[core]") {
  test::ScratchDir dir("atomic");
  std::string target = dir / "out.json";
  {
    AtomicFile f(target);
    std::ofstream(f.temp_path()) << "partial";
    CHECK(std::filesystem::exists(f.temp_path()));
  }
  CHECK_FALSE(std::filesystem::exists(target));
  CHECK(std::distance(std::filesystem::directory_iterator(dir.path), {}) == 0);

  write_file_atomic(target, "hello");
  std::ifstream in(target);
  std::string s;
  in >> s;
  CHECK(s == "hello");
}

TEST_CASE("write_file_atomic into a missing folder is an IOError", "[core]") {
  test::ScratchDir dir("atomic2");
  CHECK_THROWS_AS(write_file_atomic(dir / "no/such/dir/out.json", "x"), IOError);
}
