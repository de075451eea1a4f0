#!/usr/bin/env bash
# Fetch libmujoco 3.17.0 (the exact version mujoco-rs 7.0.0 binds) from the PyPI wheel into
# <repo>/.deps/mujoco, and make sure the EGL/Mesa runtime for offscreen rendering is installed.
# Idempotent: re-running does nothing when everything is already present.
# Debian's MuJoCo package is too old, so the PyPI wheel is the source of the shared library.
set -euo pipefail

MUJOCO_VERSION="3.17.0"
SCRIPT_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
REPO_ROOT="$(cd "${SCRIPT_DIR}/.." && pwd)"
DEPS="${REPO_ROOT}/.deps"
MJ_DIR="${DEPS}/mujoco"
LIB_DIR="${MJ_DIR}/lib"
INC_DIR="${MJ_DIR}/include"

if [[ -f "${LIB_DIR}/libmujoco.so.${MUJOCO_VERSION}" && -L "${LIB_DIR}/libmujoco.so" && -d "${INC_DIR}/mujoco" ]]; then
    echo "libmujoco ${MUJOCO_VERSION} already present" >&2
else
    command -v pip >/dev/null 2>&1 || command -v pip3 >/dev/null 2>&1 || {
        echo "error: pip is needed to download the mujoco==${MUJOCO_VERSION} wheel" >&2
        exit 1
    }
    PIP="$(command -v pip || command -v pip3)"
    TMP="$(mktemp -d)"
    trap 'rm -rf "${TMP}"' EXIT
    "${PIP}" download --no-deps --only-binary=:all: "mujoco==${MUJOCO_VERSION}" -d "${TMP}" >&2
    WHEEL="$(ls "${TMP}"/mujoco-"${MUJOCO_VERSION}"-*.whl | head -n1)"
    mkdir -p "${TMP}/unz"
    python3 -m zipfile -e "${WHEEL}" "${TMP}/unz" 2>/dev/null || unzip -q "${WHEEL}" -d "${TMP}/unz"
    SO="$(find "${TMP}/unz" -name "libmujoco.so.${MUJOCO_VERSION}" | head -n1)"
    HDR="$(find "${TMP}/unz" -type f -path '*include/mujoco/mujoco.h' | head -n1)"
    [[ -n "${SO}" ]] || { echo "error: libmujoco.so.${MUJOCO_VERSION} not found in ${WHEEL}" >&2; exit 1; }
    [[ -n "${HDR}" ]] || { echo "error: include/mujoco/mujoco.h not found in ${WHEEL}" >&2; exit 1; }
    mkdir -p "${LIB_DIR}" "${INC_DIR}"
    cp "${SO}" "${LIB_DIR}/libmujoco.so.${MUJOCO_VERSION}"
    rm -rf "${INC_DIR}/mujoco"
    cp -r "$(dirname "${HDR}")" "${INC_DIR}/mujoco"
    ln -sfn "libmujoco.so.${MUJOCO_VERSION}" "${LIB_DIR}/libmujoco.so"
    echo "installed libmujoco ${MUJOCO_VERSION} into ${LIB_DIR}" >&2
fi

# Offscreen rendering runs on Mesa's software EGL (no X, no GPU).
if ! ldconfig -p | grep -q 'libEGL\.so'; then
    echo "EGL runtime missing; installing Mesa EGL packages" >&2
    SUDO=""
    [[ "$(id -u)" -eq 0 ]] || SUDO="sudo"
    ${SUDO} apt-get update
    ${SUDO} apt-get install -y libegl1 libegl-mesa0 libgl1-mesa-dri libgles2
fi

echo "${LIB_DIR}"
