#!/usr/bin/env bash
# Debian packages the workbench needs beyond PyPI: libfreenect (the Kinect v1 driver and its fakenect
# replay library, used by `rnrnav record kinect` and its tests) and chromium (the headless browser the
# tests show Rerun's web viewer to). Installs them when missing and root;
# exits 1 (after a warning) when they are missing and cannot be installed, so that make asks again.
set -euo pipefail
PACKAGES=(libfreenect0.5 libfreenect-bin chromium)
missing=()
for p in "${PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if [ "$(id -u)" -ne 0 ] || ! command -v apt-get >/dev/null; then
    echo "warning: missing Debian packages ${missing[*]} (sudo apt-get install ${missing[*]}); Kinect and browser tests will skip" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null 2>&1 \
    || { apt-get update -qq >/dev/null && apt-get install -y --no-install-recommends "${missing[@]}" >/dev/null; }
echo "installed ${missing[*]}"
