#!/usr/bin/env bash
# Fails (exit 1) when a C++ file of the repository is not formatted as .clang-format says, and
# lists the files with how to fix them. `--fix` reformats them instead.
#   tools/dev/check-format.sh            check every tracked or new *.cpp/*.hpp (ctest: zstar_format)
#   tools/dev/check-format.sh --fix      rewrite them in place
#   tools/dev/check-format.sh FILE...    only these files (the pre-commit hook)
set -euo pipefail
cd "$(dirname "$0")/../.."

fix=0
if [ "${1:-}" = "--fix" ]; then
    fix=1
    shift
fi
format=$(command -v clang-format-14 || command -v clang-format || true)
if [ -z "$format" ]; then
    echo "check-format: clang-format is not installed (apt-get install clang-format)" >&2
    exit 77  # ctest: skipped
fi

if [ $# -gt 0 ]; then
    files=("$@")
elif git rev-parse --git-dir >/dev/null 2>&1; then
    # Tracked files and new ones not yet added (but not ignored ones such as build trees), so
    # that a file created for the next commit is checked before it is committed.
    mapfile -t files < <(git ls-files --cached --others --exclude-standard -- '*.cpp' '*.hpp')
else
    mapfile -t files < <(find . -path ./build\* -prune -o \( -name '*.cpp' -o -name '*.hpp' \) -print)
fi

existing=()
for f in "${files[@]}"; do
    [ -f "$f" ] && existing+=("$f")  # a file deleted but not yet committed is left out
done
files=("${existing[@]}")
if [ "$fix" -eq 1 ]; then
    "$format" -i "${files[@]}"
    exit 0
fi
bad=()
for f in "${files[@]}"; do
    "$format" --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if [ ${#bad[@]} -gt 0 ]; then
    echo "check-format: ${#bad[@]} file(s) differ from .clang-format:" >&2
    printf '  %s\n' "${bad[@]}" >&2
    echo "fix with: tools/dev/check-format.sh --fix (or clang-format -i FILE)" >&2
    exit 1
fi
echo "check-format: ${#files[@]} files formatted as .clang-format says"
