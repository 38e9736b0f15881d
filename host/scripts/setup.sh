#!/usr/bin/env bash
# Installs everything ercube needs on a fresh Debian 12 machine. Idempotent: packages already
# present are left alone, and apt is only consulted when something is missing.
set -euo pipefail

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
