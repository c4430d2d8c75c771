#!/usr/bin/env bash
# Creates target/ogc-venv, a Python venv with OWSLib (a third-party OGC API client), for
# tests/ogc_client.rs. Idempotent: a finished venv (target/ogc-venv/.ok) is left alone.
#
# On success it writes target/ogc-venv/.ok; on failure (no python3, no venv module, no network)
# it removes the half-built venv, writes pip's error to target/ogc-venv-failed.txt and still
# exits 0, so CI goes on and the test skips, saying why. With neither file the test fails:
# the set-up was not run.
set -uo pipefail
cd "$(dirname "$0")/../.."
OWSLIB_VERSION="0.35.0"
VENV="target/ogc-venv"
FAILED="target/ogc-venv-failed.txt"
mkdir -p target

if [ -e "$VENV/.ok" ] && grep -qx "OWSLib==$OWSLIB_VERSION" "$VENV/.ok"; then
    echo "ogc venv: $VENV already has OWSLib $OWSLIB_VERSION"
    exit 0
fi

fail() {
    echo "ogc venv: $1; the OWSLib test will skip (details in $FAILED)"
    { echo "$1"; [ -n "${2:-}" ] && cat "$2"; } > "$FAILED"
    rm -rf "$VENV"
    exit 0
}

rm -rf "$VENV" "$FAILED"
LOG="$(mktemp)"
trap 'rm -f "$LOG"' EXIT
echo "ogc venv: creating $VENV"
command -v python3 >/dev/null 2>&1 || fail "python3 not found"
python3 -m venv "$VENV" >"$LOG" 2>&1 || fail "python3 -m venv failed" "$LOG"
echo "ogc venv: pip install OWSLib==$OWSLIB_VERSION"
"$VENV/bin/python" -m pip install --disable-pip-version-check --quiet \
    "OWSLib==$OWSLIB_VERSION" >"$LOG" 2>&1 || fail "pip install OWSLib==$OWSLIB_VERSION failed" "$LOG"
"$VENV/bin/python" -c "from owslib.ogcapi.processes import Processes" >"$LOG" 2>&1 ||
    fail "OWSLib installed but owslib.ogcapi.processes does not import" "$LOG"
echo "OWSLib==$OWSLIB_VERSION" > "$VENV/.ok"
echo "ogc venv: ready ($("$VENV/bin/python" --version 2>&1), OWSLib $OWSLIB_VERSION)"
