#!/usr/bin/env bash
# Installs what demdeck needs from the system, only when it is missing: the HDF5 C library
# (the `hdf5` crate links against it) and pkg-config to find it. Debian/Ubuntu only.
set -euo pipefail
missing=()
pkg-config --exists hdf5 2>/dev/null || [ -e /usr/lib/x86_64-linux-gnu/hdf5/serial/libhdf5.so ] || missing+=(libhdf5-dev)
command -v pkg-config >/dev/null || missing+=(pkg-config)
if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}" >&2
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
