#!/usr/bin/env bash
# Installs every Debian package rtpara needs to build, test and demo.
# Idempotent and a quick no-op when all are present. As root it runs
# apt-get; otherwise it prints the exact command to run.
#   install-deps.sh                 install what is missing
#   install-deps.sh --check-quiet   exit 0 when nothing is missing, 1 otherwise
#   install-deps.sh --list-missing [build]
#                                   print the missing packages (with build:
#                                   of those `make` needs to build) on one
#                                   line; nothing where dpkg cannot tell
set -u
# what `make` needs to compile and link every program
build_pkgs=(
    make gcc g++ pkg-config zlib1g-dev
    libzmq3-dev libpng-dev
    libosmesa6-dev libegl-dev libegl1-mesa-dev libopengl-dev libgl-dev libgles-dev
    libglfw3-dev libglew-dev libstb-dev
    libteem-dev libnifti2-dev libgdcm-dev
)
pkgs=(
    "${build_pkgs[@]}"
    glslang-tools
    mricron-data
    xvfb xauth xdotool x11-utils
    valgrind clang libclang-rt-14-dev clang-tidy clang-format cppcheck
    slurm-wlm munge openssh-server openssh-client iproute2 util-linux python3
)
if [ "${1:-}" = "--list-missing" ]; then
    [ "${2:-}" = build ] && pkgs=("${build_pkgs[@]}")
    command -v dpkg-query >/dev/null 2>&1 || exit 0
fi
missing=()
for p in "${pkgs[@]}"; do
    s=$(dpkg-query -W -f='${Status}' "$p" 2>/dev/null)
    [ "$s" = "install ok installed" ] || missing+=("$p")
done
if [ "${1:-}" = "--check-quiet" ]; then
    [ ${#missing[@]} -eq 0 ]
    exit
fi
if [ "${1:-}" = "--list-missing" ]; then
    echo "${missing[*]}"
    exit 0
fi
if [ ${#missing[@]} -eq 0 ]; then
    echo "install-deps: all ${#pkgs[@]} packages present"
    exit 0
fi
cmd="apt-get install -y --no-install-recommends ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
    echo "install-deps: missing packages: ${missing[*]}" >&2
    echo "install-deps: run as root:  apt-get update && $cmd" >&2
    exit 1
fi
echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
if ! apt-get install -y --no-install-recommends "${missing[@]}"; then
    apt-get update && apt-get install -y --no-install-recommends "${missing[@]}" || {
        echo "install-deps: apt-get failed for: ${missing[*]}" >&2; exit 1; }
fi
