#pragma once
// Which lipbench error a call threw, and its message — for tests that check both.
#include <exception>
#include <string>

#include "core/error.hpp"

namespace lipbench::test {

struct Caught {
  std::string kind, what;
};

template <typename F>
Caught catch_error(F&& f) {
  try {
    f();
  } catch (const FormatError& e) {
    return {"FormatError", e.what()};
  } catch (const InputError& e) {
    return {"InputError", e.what()};
  } catch (const IOError& e) {
    return {"IOError", e.what()};
  } catch (const std::exception& e) {
    return {"other", e.what()};
  }
  return {"none", ""};
}

}  // namespace lipbench::test
