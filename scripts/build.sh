#!/usr/bin/env bash
# Configures and builds tensorcal into build/. The README's two commands both call
# this with the same flags, so whichever runs second reuses the first one's build.
#
# -O2 -g1: optimised as the package ships, with line tables (a crash's backtrace
# names file and line) but not the full debug information of -g, which costs a
# third of the compile time for the Eigen- and Ceres-heavy files. ccache, when
# installed (scripts/deps.sh installs it), makes a rebuild of a wiped build/
# cheap; CI keeps its cache outside the pristine root (docs/ci.md).
set -euo pipefail
cd "$(dirname "$0")/.."
launcher=()
if command -v ccache >/dev/null; then launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache); fi
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTENSORCAL_WERROR=ON \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" "${launcher[@]}" "$@" >/dev/null
cmake --build build --parallel "$(nproc)"
