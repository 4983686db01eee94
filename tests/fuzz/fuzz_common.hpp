// Shared by the libFuzzer harnesses: what counts as an expected outcome and what is a finding.
// A reader may accept its input or refuse it with axisid::InputError (bad content) or
// std::invalid_argument (a caller's bad argument); anything else - a crash, another exception,
// a leak, undefined behaviour, or a broken round-trip property - is a finding.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <stdexcept>

#include "axisid/axis/errors.hpp"

namespace axisid::fuzz {

/// Runs `f`; InputError and std::invalid_argument are expected refusals (returns false), success
/// returns true, any other exception escapes to libFuzzer (reported as a finding).
template <typename F>
bool accepted(F&& f) {
  try {
    f();
    return true;
  } catch (const axisid::InputError&) {
    return false;
  } catch (const std::invalid_argument&) {
    return false;
  }
}

/// A broken property: prints what and aborts, so libFuzzer saves the input.
[[noreturn]] inline void finding(const char* what) {
  std::fprintf(stderr, "axisid fuzz finding: %s\n", what);
  std::abort();
}

}  // namespace axisid::fuzz
