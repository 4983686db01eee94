#!/usr/bin/env bash
# The layout check, ctest's format.check (tests/CMakeLists.txt; docs/tests.md): every tracked C++
# source (git ls-files '*.cpp' '*.hpp' '*.h') is as clang-format 14 writes it with the
# repository's .clang-format. Usage: check.sh SOURCE_DIR [CLANG_FORMAT]
# Exit 0: formatted; 1: a file is not (clang-format's warnings name it; `clang-format -i FILE`
# formats it); 77: skipped (ctest's SKIP_RETURN_CODE), with the reason: no clang-format 14, or
# SOURCE_DIR is not a git checkout.
set -uo pipefail
src=${1:?usage: check.sh SOURCE_DIR [CLANG_FORMAT]}
cf=${2:-clang-format}
skip() { echo "format.check: skipped: $*"; exit 77; }

command -v "$cf" >/dev/null 2>&1 ||
  skip "clang-format not found ('$cf'); Debian: apt-get install clang-format (.ci/deps.sh installs it)"
version=$("$cf" --version 2>/dev/null | sed -n 's/.*version \([0-9][0-9]*\)\..*/\1/p' | head -n 1)
# Another major version lays some constructs out differently: the tree is clang-format 14's.
[ "$version" = 14 ] || skip "$cf is version '${version:-unknown}', the tree is laid out by clang-format 14"
git -c safe.directory='*' -C "$src" rev-parse --is-inside-work-tree >/dev/null 2>&1 ||
  skip "$src is not a git checkout (the files checked are git ls-files')"

cd "$src" || exit 1
mapfile -d '' files < <(git -c safe.directory='*' ls-files -z -- '*.cpp' '*.hpp' '*.h')
if [ "${#files[@]}" -lt 100 ]; then
  echo "format.check: only ${#files[@]} C++ files tracked in $src: not the axisid tree?"
  exit 1
fi
out=$("$cf" --dry-run -Werror --style=file "${files[@]}" 2>&1)
status=$?
if [ "$status" -eq 0 ] && [ -z "$out" ]; then
  echo "format.check: ${#files[@]} files formatted (clang-format $version, .clang-format)"
  exit 0
fi
bad=$(printf '%s\n' "$out" | sed -n 's/^\([^:]*\):[0-9]*:[0-9]*: error: .*/\1/p' | sort -u)
printf '%s\n' "$out" | head -n 40
echo "format.check: FAILED: $(printf '%s\n' "$bad" | grep -c .) of ${#files[@]} files not as clang-format $version writes them:"
printf '  %s\n' $bad
echo "format.check: fix with: clang-format -i <file> (in $src)"
exit 1
