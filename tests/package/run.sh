#!/usr/bin/env bash
# The C++ package from outside: installs the release build into a temporary prefix, then builds
# and runs two tiny consumers, one with find_package(axisid CONFIG REQUIRED) against that
# prefix, one with add_subdirectory of the source tree, each with a second program that links
# axisid::figures alone (no libident). Usage: tests/package/run.sh [build dir]
# (default build, which must be configured and built). Part of .ci/run (stage 'package').
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
build=${1:-$root/build}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Runs a step quietly; on failure prints its output.
quiet() {
  if ! "$@" >"$work/step.log" 2>&1; then
    cat "$work/step.log" >&2
    echo "package: FAILED: $*" >&2
    exit 1
  fi
}
echo "-- install $build into $work/prefix"
quiet cmake --install "$build" --prefix "$work/prefix"
test -f "$work/prefix/lib/cmake/axisid/axisidConfig.cmake"
test -f "$work/prefix/include/axisid/ident/fit.hpp"
test -f "$work/prefix/include/axisid/report/report.hpp"
test -f "$work/prefix/lib/libaxisid-figures.a" || test -f "$work/prefix/lib/libaxisid-figures.so"
test -x "$work/prefix/bin/axisid"
echo "-- find_package consumer"
quiet cmake -S "$here/find_package" -B "$work/fp" -DCMAKE_PREFIX_PATH="$work/prefix" \
      -DCMAKE_BUILD_TYPE=Release
quiet cmake --build "$work/fp" -j2
"$work/fp/consumer" | tail -1
"$work/fp/figures_consumer"
echo "-- add_subdirectory consumer"
quiet cmake -S "$here/add_subdirectory" -B "$work/as" -DAXISID_SOURCE_DIR="$root" \
      -DCMAKE_BUILD_TYPE=Release
quiet cmake --build "$work/as" -j2 --target consumer figures_consumer
"$work/as/consumer" | tail -1
"$work/as/figures_consumer"
echo "package: both consumers built and ran"
