#!/usr/bin/env bash
# Installs a built tree into a scratch prefix and builds two small programs against the installed
# copy only: one with find_package(surfelwave), one with a plain compiler line from pkg-config.
# Usage: run_consumer.sh BUILD_DIR [CXX [FLAGS]]   (FLAGS: for compiling and linking, e.g. sanitizers)
set -euo pipefail

build=$(cd "$1" && pwd)
cxx=${2:-c++}
flags_extra=${3:-}
here=$(cd "$(dirname "$0")" && pwd)
work="$build/test-tmp/install-consumer"  # only this test writes here, so ctest -j is safe
prefix="$work/prefix"
rm -rf "$work"
mkdir -p "$work"

# Runs a command with its output in LOG, shown only when it fails.
quietly() {
  local log=$1
  shift
  "$@" >"$log" 2>&1 || { cat "$log" >&2; echo "run_consumer: failed: $*" >&2; return 1; }
}

quietly "$work/install.log" cmake --install "$build" --prefix "$prefix"

# Every quoted include of an installed header must name another installed header.
status=0
for header in "$prefix"/include/surfelwave/*.h; do
  while read -r included; do
    if [ ! -f "$prefix/include/$included" ]; then
      echo "run_consumer: $(basename "$header") includes \"$included\", which is not installed" >&2
      status=1
    fi
  done < <(sed -n 's/^[[:space:]]*#[[:space:]]*include[[:space:]]*"\([^"]*\)".*/\1/p' "$header")
done
[ "$status" -eq 0 ] || exit 1

echo "run_consumer: find_package(surfelwave)"
quietly "$work/cmake-configure.log" cmake -S "$here/consumer" -B "$work/cmake-consumer" -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_CXX_COMPILER="$cxx" -DCMAKE_CXX_FLAGS="$flags_extra" -DCMAKE_EXE_LINKER_FLAGS="$flags_extra" \
  -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_FIND_PACKAGE_NO_PACKAGE_REGISTRY=ON
grep -q "^surfelwave_DIR:PATH=$prefix/" "$work/cmake-consumer/CMakeCache.txt" ||
  { echo "run_consumer: find_package found a surfelwave outside $prefix" >&2; exit 1; }
quietly "$work/cmake-build.log" cmake --build "$work/cmake-consumer"
"$work/cmake-consumer/consumer"

echo "run_consumer: pkg-config surfelwave"
pc=$(find "$prefix" -name surfelwave.pc -print -quit)
[ -n "$pc" ] || { echo "run_consumer: surfelwave.pc not installed" >&2; exit 1; }
flags=$(PKG_CONFIG_PATH="$(dirname "$pc")" pkg-config --cflags --libs surfelwave)
echo "run_consumer: $cxx -std=c++20 -O1 $flags_extra main.cpp $flags"
# shellcheck disable=SC2086  # the flags are words
"$cxx" -std=c++20 -O1 $flags_extra "$here/consumer/main.cpp" -o "$work/pkg-config-consumer" $flags
LD_LIBRARY_PATH="$(dirname "$(dirname "$pc")")${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}" "$work/pkg-config-consumer"

# A build with the Python module installs it where Debian's interpreter finds it under a prefix.
module=$(find "$prefix" -path '*/dist-packages/surfelwave.*.so' -print -quit)
if [ -n "$module" ]; then
  echo "run_consumer: import surfelwave from $(dirname "$module")"
  PYTHONPATH="$(dirname "$module")" /usr/bin/python3 -c \
    "import surfelwave; assert surfelwave.__file__.startswith('$prefix'), surfelwave.__file__; print(surfelwave.__version__)"
fi
