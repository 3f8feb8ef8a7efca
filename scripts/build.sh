#!/usr/bin/env bash
# Configures and builds tensorcal into build/. The README's two commands both call
# this with the same flags, so whichever runs second reuses the first one's build.
set -euo pipefail
cd "$(dirname "$0")/.."
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DTENSORCAL_WERROR=ON "$@" >/dev/null
cmake --build build --parallel "$(nproc)"
