#!/usr/bin/env bash
# Installs the Debian packages modgait needs (headless OpenGL for MuJoCo rendering, ffmpeg, chromium for
# the browser test; cmake, g++ and GoogleTest for the firmware's host build). Skips what is present; does
# nothing without root/apt (then install them yourself).
set -u
pkgs=(libegl1 libgl1 libosmesa6 libglx-mesa0 libegl-mesa0 libgles2 ffmpeg chromium cmake g++ libgtest-dev)
missing=()
for p in "${pkgs[@]}"; do dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p"); done
[ ${#missing[@]} -eq 0 ] && exit 0
if command -v apt-get >/dev/null 2>&1 && [ "$(id -u)" = 0 ]; then
  echo "installing system packages: ${missing[*]}"
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}") >/dev/null \
    || echo "warning: could not install ${missing[*]} (rendering/browser tests will be skipped)"
else
  echo "warning: missing system packages ${missing[*]}; install them with apt (rendering/browser tests are skipped)"
fi
exit 0
