#!/usr/bin/env bash
# Create <repo>/.deps/colcon-venv with colcon and its Rust extensions (colcon-cargo,
# colcon-ros-cargo, and the `cargo ament-build` subcommand) from scripts/requirements-colcon.txt,
# all from PyPI. Idempotent: does nothing when the venv already matches the requirements file.
# Prints the venv's bin directory; put it first on PATH to use `colcon` and `cargo ament-build`.
#
# Why a venv of its own, not .deps/venv: colcon-core brings pytest, setuptools and empy
# constraints of its own, and .deps/venv holds the test peers with their own pins (numpy<2,
# langgraph, cyclonedds); kept apart, neither set can break the other, and each venv is rebuilt
# only when its own requirements file changes.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
mkdir -p "${REPO_ROOT}/.deps"
# The physical path: console scripts record it in their #! line, and .deps may be a symlink
# shared by several work trees.
VENV="$(cd "${REPO_ROOT}/.deps" && pwd -P)/colcon-venv"
REQ="${REPO_ROOT}/scripts/requirements-colcon.txt"
STAMP="${VENV}/.requirements.sha256"
want="$(sha256sum "${REQ}" | cut -d' ' -f1)"
if [[ -f "${STAMP}" && "$(cat "${STAMP}")" == "${want}" && -x "${VENV}/bin/cargo-ament-build" &&
    "$(head -n1 "${VENV}/bin/colcon" 2>/dev/null)" == "#!${VENV}/bin/python"* ]]; then
    echo "colcon already installed in ${VENV}" >&2
else
    rm -rf "${VENV}"
    python3 -m venv "${VENV}"
    "${VENV}/bin/python" -m pip install --quiet --disable-pip-version-check -r "${REQ}"
    echo "${want}" > "${STAMP}"
    echo "installed colcon into ${VENV}" >&2
fi
echo "${VENV}/bin"
