#!/usr/bin/env bash
# Installs everything ercube needs on a fresh Debian 12 machine. Idempotent: packages already
# present are left alone, and apt is only consulted when something is missing.
#
#   bash host/scripts/setup.sh            what ercube needs to build, test and run
#   bash host/scripts/setup.sh --peers    also the peer renderers the benches compare against
#                                         (VTK: host/scripts/vtk_peer_bench.py); never by default
set -euo pipefail

peers=0
for arg in "$@"; do
  case "$arg" in
    --peers) peers=1 ;;
    -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "setup: unknown option $arg (expected --peers)" >&2; exit 64 ;;
  esac
done

packages=(
  g++ cmake ninja-build pkg-config        # toolchain (C++20, CMake >= 3.25)
  libglm-dev                              # all vector and camera math
  libopenimageio-dev                      # image output, the 2D warp, TIFF-stack input
  libcli11-dev                            # command line
  libtomlplusplus-dev                     # scene and sweep files
  libfmt-dev                              # formatting
  nlohmann-json3-dev                      # report.json and statistics export
  libnifti2-dev zlib1g-dev                # NIfTI-1 reader (.nii, .nii.gz)
  libgtest-dev googletest                 # unit tests under CTest
  libbenchmark-dev                        # kernel benchmark
  libsystemc-dev                          # SystemC 2.3, only as the benchmark peer
  python3-matplotlib                      # plots of sweeps and reproductions
  openimageio-tools                       # oiiotool: reproduce_paper.py reads the EXR outputs with it
  mricron-data                            # real data: MRI head ch2.nii.gz
  libvolpack1-dev                         # real data: brainsmall.den
  gtkwave                                 # vcd2fst: tests that the --vcd waveforms are readable
)

if ((peers)); then
  packages+=(
    python3-vtk9                          # VTK's CPU ray caster, only as the benchmark peer
    xvfb                                  # Debian's VTK draws through X only: Xvfb is its offscreen screen
    libgl1-mesa-dri                       # Mesa's software OpenGL (llvmpipe) inside Xvfb
  )
fi

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]})); then
  echo "setup: installing ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
  echo "setup: all packages present"
fi
