#!/usr/bin/env bash
# One-stop set-up on Debian 12: installs what is missing (apt packages, .venv, the package),
# then runs a task. Idempotent and quick when everything is there.
#   bash tools/dev.sh demo    the main job: render the cloud picture to out/clouds.png
#   bash tools/dev.sh test    the test suite (CI runs exactly this)
#   bash tools/dev.sh setup   only the set-up
set -euo pipefail
cd "$(dirname "$0")/.."

APT_PACKAGES=(python3 python3-venv mesa-vulkan-drivers libvulkan1 vulkan-validationlayers glslang-tools spirv-tools vulkan-tools xvfb xdotool)
# what the tests need beyond: OpenVDB for the .vdb exports, and the real clients they open the exports in
TEST_APT_PACKAGES=(python3-openvdb blender chromium)

setup() {
    local missing=() p
    for p in "${APT_PACKAGES[@]}" "$@"; do
        dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
    done
    if ((${#missing[@]})); then
        local sudo=""
        [ "$(id -u)" -eq 0 ] || sudo="sudo"
        echo "dev.sh: installing ${missing[*]}" >&2
        $sudo apt-get update -q >&2
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}" >&2
    fi
    local py="${PYTHON:-python3}"
    if ! "$py" -c 'import sys; sys.exit(sys.version_info < (3, 11))'; then
        echo "dev.sh: $py is older than Python 3.11" >&2
        exit 2
    fi
    [ -x .venv/bin/python ] || "$py" -m venv .venv
    # Reinstall only when pyproject.toml changed (the package itself is an editable install).
    local stamp=.venv/.vkclouds-installed want
    want=$(sha256sum pyproject.toml | cut -d' ' -f1)
    if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
        .venv/bin/python -m pip install -q --upgrade pip >&2
        .venv/bin/python -m pip install -q -e '.[all,test]' >&2
        echo "$want" >"$stamp"
    fi
    # lavapipe warns without a runtime dir
    if [ -z "${XDG_RUNTIME_DIR:-}" ]; then
        export XDG_RUNTIME_DIR
        XDG_RUNTIME_DIR=$(mktemp -d /tmp/vkclouds-xdg.XXXXXX)
    fi
}

task="${1:-demo}"
shift || true
if [ "$task" = test ]; then
    command -v npm >/dev/null || TEST_APT_PACKAGES+=(npm)  # three.js for the browser tests comes from the npm registry
    setup "${TEST_APT_PACKAGES[@]}"
else
    setup
fi
case "$task" in
    setup) ;;
    demo)
        mkdir -p out
        .venv/bin/vkclouds capture -o out/clouds.png "$@"
        ;;
    test) exec .venv/bin/python -m pytest -q "$@" ;;
    *) echo "usage: bash tools/dev.sh demo|test|setup" >&2; exit 2 ;;
esac
