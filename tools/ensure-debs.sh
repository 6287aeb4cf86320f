#!/usr/bin/env bash
# Ensure the Debian packages named on the command line are installed.
# As root: apt-get update, then apt-get install the missing ones.
# Otherwise: stop with the exact apt-get line a user has to run.
set -euo pipefail
missing=()
for pkg in "$@"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed"; then
        missing+=("$pkg")
    fi
done
if [ ${#missing[@]} -eq 0 ]; then
    exit 0
fi
if [ "$(id -u)" -eq 0 ]; then
    echo "ensure-debs: installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}"
else
    echo "ensure-debs: missing Debian packages; run: sudo apt-get install -y ${missing[*]}" >&2
    exit 1
fi
