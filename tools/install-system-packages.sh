#!/usr/bin/env bash
# Debian packages aobench needs: a libLLVM >= 16 for drjit's llvm backend (drjit aborts with
# bookworm's LLVM 15), Mesa's EGL + llvmpipe for headless OpenGL, and cairo with the DejaVu fonts
# for the report's PNG and PDF copies of its SVG figures (CairoSVG). Idempotent: when all
# are present this is one dpkg query and no network. glslang-tools and spirv-tools compile each
# method's shader to SPIR-V for its instruction count (docs/timing.md, "Counted cost").
set -euo pipefail
packages=(libllvm19 libegl1 libegl-mesa0 libgl1-mesa-dri libcairo2 fonts-dejavu-core glslang-tools spirv-tools)

if ! command -v dpkg-query >/dev/null 2>&1; then
    # not Debian: only check what drjit needs and say what to install
    python3 aobench/runtime/llvm.py --check && exit 0
    echo "aobench: install a libLLVM >= 16 and Mesa's EGL/GL drivers with your package manager" >&2
    exit 1
fi

missing=()
for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
# another libLLVM >= 16 already installed is as good as libllvm19
if [[ " ${missing[*]} " == *" libllvm19 "* ]] && python3 aobench/runtime/llvm.py --check 2>/dev/null; then
    missing=("${missing[@]/libllvm19}")
    missing=(${missing[@]})
fi
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -ne 0 ]; then
    echo "aobench: missing Debian packages: ${missing[*]}" >&2
    echo "aobench: install them as root: sudo apt-get install ${missing[*]}" >&2
    exit 1
fi
echo "aobench: installing Debian packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends "${missing[@]}"
