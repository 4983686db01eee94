/// @file
/// Error types shared by every axisid library. Bad input data (a file's content) throws
/// InputError, which the `axisid` program maps to exit code 1; a wrong argument from a caller
/// (a programming or usage error) throws std::invalid_argument, mapped to exit code 2.
#pragma once

#include <stdexcept>
#include <string>

namespace axisid {

/// Bad input data: names the source (file), where in it (line, column or key) and the problem.
class InputError : public std::runtime_error {
 public:
  /// @param source file name (or "<string>"), @param location "line 12, column 'w'", "key 'xi'"
  /// or empty, @param problem what is wrong, as a sentence fragment.
  InputError(std::string source, std::string location, std::string problem)
      : std::runtime_error(compose(source, location, problem)),
        source_(std::move(source)),
        location_(std::move(location)),
        problem_(std::move(problem)) {}

  const std::string& source() const noexcept { return source_; }
  const std::string& location() const noexcept { return location_; }
  const std::string& problem() const noexcept { return problem_; }

 private:
  static std::string compose(const std::string& s, const std::string& l, const std::string& p) {
    std::string m = s.empty() ? std::string("<input>") : s;
    if (!l.empty()) m += ": " + l;
    return m + ": " + p;
  }
  std::string source_, location_, problem_;
};

/// A numerical failure (diverging simulation, integrator or optimiser error), with what was tried.
class NumericalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace axisid
