// The one source of lipbench_test_main compiled with the tests' precompiled header (test_main.cpp
// cannot: Catch2's CATCH_CONFIG_RUNNER must come before its header), so that CMake builds the header
// every test executable reuses (tests/CMakeLists.txt).
namespace lipbench::test {
int precompiled_header_host = 0;
}  // namespace lipbench::test
