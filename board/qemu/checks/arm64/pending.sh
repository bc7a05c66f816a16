#!/usr/bin/env bash
# The arm64 guest's checks that have no facet code to run: reported PENDING by run-tests.sh.
set -euo pipefail
echo "arm64-v4l2-probe: the aarch64 preset (cmake/cross_core.cmake) builds hal's error/clock/data only, no facet-hal-probe; the v4l2 backend needs hal/src/{uri,camera,convert,v4l2_camera}.cpp cross-built, and convert.cpp links libturbojpeg, which has no arm64 library here (libturbojpeg0-dev:arm64 not installed)"
echo "arm64-facetd: facetd is not cross-built (no arm64 OpenCV, libcamera, Eigen in the cross sysroot)"
