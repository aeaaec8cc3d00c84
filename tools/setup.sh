#!/usr/bin/env bash
# Installs what demdeck needs from the system, only when it is missing: the HDF5 C library
# (the `hdf5` crate links against it), pkg-config to find it, and LIGGGHTS 3.8.0 (the
# reference simulator the validation tests run side by side). Debian/Ubuntu only.
set -euo pipefail
missing=()
pkg-config --exists hdf5 2>/dev/null || missing+=(libhdf5-dev)
command -v pkg-config >/dev/null || missing+=(pkg-config)
command -v liggghts >/dev/null || missing+=(liggghts)
if [ ${#missing[@]} -gt 0 ]; then
    echo "setup: installing ${missing[*]}" >&2
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi
