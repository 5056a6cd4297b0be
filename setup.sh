#!/usr/bin/env bash
# One-step setup on a fresh Debian machine: system packages, a virtualenv with
# every Python dependency (the spaCy English model included), and the Vosk model.
# Safe to run again: each step is skipped when already done.
set -euo pipefail
cd "$(dirname "$0")"

# Debian packages: espeak-ng (fallback voice), sox (audio tools), libsndfile1
# (soundfile), libportaudio2 (sounddevice, the microphone path); xvfb, xdotool and
# Mesa's software OpenGL (libgl1-mesa-dri, libglx-mesa0) for `showme sim --gui` under a
# virtual X server and the test that drags a block with the mouse (tests/test_gui.py); chromium
# for the browser page's tests (tests/test_web.py drives it headless with Playwright, which the
# dev extra installs; Playwright's own browser download is not used).
deb_packages=(espeak-ng sox libsndfile1 libportaudio2 xvfb xdotool libgl1-mesa-dri libglx-mesa0 chromium)
missing=()
for pkg in "${deb_packages[@]}"; do
    dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
    sudo=""
    [ "$(id -u)" -eq 0 ] || sudo="sudo"
    echo "setup: installing Debian packages: ${missing[*]}" >&2
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
fi

# Python: a project virtualenv, so nothing depends on what is installed globally.
python=${PYTHON:-python3}
if [ ! -x .venv/bin/python ]; then
    "$python" -m venv .venv
fi
stamp=.venv/.showme-installed
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
    echo "setup: installing Python packages into .venv" >&2
    .venv/bin/python -m pip install -q --upgrade pip
    .venv/bin/python -m pip install -q -e ".[dev]"
    touch "$stamp"
fi

# The Vosk English model (Maven Central's com.alphacephei:vosk-model-en, or the
# official download where Maven is missing), unpacked under ~/.cache/showme/models.
.venv/bin/python -m nlu.models fetch >&2
