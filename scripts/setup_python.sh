#!/usr/bin/env bash
# Create <repo>/.deps/venv with the Python test peers of scripts/requirements-test.txt.
# Idempotent: does nothing when the venv already matches the requirements file.
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${REPO_ROOT}/.deps/venv"
REQ="${REPO_ROOT}/scripts/requirements-test.txt"
STAMP="${VENV}/.requirements.sha256"
want="$(sha256sum "${REQ}" | cut -d' ' -f1)"
if [[ -x "${VENV}/bin/python" && -f "${STAMP}" && "$(cat "${STAMP}")" == "${want}" ]]; then
    echo "python test peers already installed in ${VENV}" >&2
    exit 0
fi
python3 -m venv "${VENV}"
"${VENV}/bin/python" -m pip install --quiet --disable-pip-version-check -r "${REQ}"
echo "${want}" > "${STAMP}"
echo "installed python test peers into ${VENV}" >&2
