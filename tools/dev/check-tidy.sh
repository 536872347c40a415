#!/usr/bin/env bash
# clang-tidy 14 with .clang-tidy over the project's own sources (the .cpp files of core, driver,
# proto, igtl, sim, fake, daemon, ctl, tools and bench; not tests), two files at a time. Fails
# (exit 1) on any finding, listing them. The whole tree costs about 8 CPU minutes (5 1/2 minutes
# on 2 cores), more than CI can spend, so by default only what changed is checked:
#   tools/dev/check-tidy.sh             the files changed since the merge-base with $TIDY_BASE
#                                       (default origin/main; when HEAD is on it, since HEAD~1, the
#                                       commit under test), uncommitted and untracked ones included;
#                                       a changed header is checked through its own .cpp (or the
#                                       first one that includes it). Without such a base: --all.
#                                       TIDY_MAX_FILES=N keeps the N most changed (by lines) and
#                                       names the others.
#   tools/dev/check-tidy.sh --all       every file (before merging a large change, or by hand)
#   tools/dev/check-tidy.sh FILE...     only these .cpp files
#   --list                              (first) prints the files it would check and exits
# BUILD_DIR (default build/, configured with the dev preset: compile_commands.json and the
# generated zstar/version.hpp) and JOBS (default 2). Suppress a finding in place with
# `// NOLINT(<check>): why` or `// NOLINTNEXTLINE(<check>): why`.
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD

list=0
if [ "${1:-}" = "--list" ]; then
    list=1
    shift
fi
build=${BUILD_DIR:-build}
jobs=${JOBS:-2}
tidy=$(command -v clang-tidy-14 || command -v clang-tidy || true)
if [ -z "$tidy" ]; then
    echo "check-tidy: clang-tidy is not installed (apt-get install clang-tidy)" >&2
    exit 77
fi
if [ ! -f "$build/compile_commands.json" ]; then
    echo "check-tidy: no $build/compile_commands.json (cmake --preset dev configures build/)" >&2
    exit 2
fi

# Every translation unit the job covers, relative to the checkout, from the compile database.
mapfile -t universe < <(python3 - "$build/compile_commands.json" "$root" <<'EOF'
import json, os, re, sys
root = sys.argv[2] + "/"
dirs = re.compile(r"^(core|driver|proto|igtl|sim|fake|daemon|ctl|tools|bench)/.*\.cpp$")
seen = set()
for entry in json.load(open(sys.argv[1])):
    path = os.path.normpath(os.path.join(entry["directory"], entry["file"]))
    rel = path[len(root):] if path.startswith(root) else path
    if dirs.match(rel) and rel not in seen:
        seen.add(rel)
        print(rel)
EOF
)

in_universe() {
    local f
    for f in "${universe[@]}"; do [ "$f" = "$1" ] && return 0; done
    return 1
}

# For a changed header: the .cpp of the same name in the same library, else the first file that
# includes it by name (findings in a header are reported from any file that includes it).
tu_for_header() {
    local header=$1 stem lib f
    stem=$(basename "$header" .hpp)
    lib=${header%%/*}
    for f in "${universe[@]}"; do
        [ "${f%%/*}" = "$lib" ] && [ "$(basename "$f" .cpp)" = "$stem" ] && { echo "$f"; return; }
    done
    local pattern="^#include [\"<]\(.*/\)\{0,1\}$(basename "$header")[\">]"
    for f in "${universe[@]}"; do
        grep -q "$pattern" "$f" && { echo "$f"; return; }
    done
}

changed_files() {
    local base=${TIDY_BASE:-origin/main} merge_base="" head
    head=$(git rev-parse HEAD)
    if git rev-parse -q --verify "$base^{commit}" >/dev/null; then
        merge_base=$(git merge-base HEAD "$base" || true)
    fi
    if [ -z "$merge_base" ] || [ "$merge_base" = "$head" ]; then
        merge_base=$(git rev-parse -q --verify HEAD~1 || true)
    fi
    if [ -z "$merge_base" ]; then
        echo "check-tidy: no base to compare with ($base, HEAD~1): checking every file" >&2
        return 1
    fi
    echo "check-tidy: files changed since $(git rev-parse --short "$merge_base")" >&2
    # "lines path": lines added and removed (binary: 0; untracked: the file's length).
    git diff --numstat --no-renames --diff-filter=d "$merge_base" -- '*.cpp' '*.hpp' |
        awk -F'\t' '{ n = ($1 == "-" ? 0 : $1 + $2); print n " " $3 }'
    git ls-files --others --exclude-standard -- '*.cpp' '*.hpp' |
        while IFS= read -r f; do echo "$(wc -l <"$f") $f"; done
}

files=()
if [ "${1:-}" = "--all" ]; then
    files=("${universe[@]}")
elif [ $# -gt 0 ]; then
    files=("$@")
elif changed=$(changed_files); then
    declare -A lines=()  # file to check -> lines changed in it and in the headers it stands for
    while read -r n f; do
        [ -n "$f" ] && [ -f "$f" ] || continue
        case "$f" in
            *.cpp) in_universe "$f" || continue ;;
            *.hpp) f=$(tu_for_header "$f") && [ -n "$f" ] || continue ;;
        esac
        lines[$f]=$((${lines[$f]:-0} + n))
    done <<<"$changed"
    if [ ${#lines[@]} -gt 0 ]; then
        mapfile -t files < <(for f in "${!lines[@]}"; do echo "${lines[$f]} $f"; done |
            sort -k1,1nr -k2,2 | cut -d' ' -f2-)
    fi
    max=${TIDY_MAX_FILES:-0}
    if [ "$max" -gt 0 ] && [ ${#files[@]} -gt "$max" ]; then
        echo "check-tidy: ${#files[@]} files changed; over TIDY_MAX_FILES=$max, not checked:" \
            "${files[*]:$max} (tools/dev/check-tidy.sh --all checks everything)" >&2
        files=("${files[@]:0:$max}")
    fi
else
    files=("${universe[@]}")
fi

if [ "$list" -eq 1 ]; then
    [ ${#files[@]} -eq 0 ] || printf '%s\n' "${files[@]}"
    exit 0
fi
if [ ${#files[@]} -eq 0 ]; then
    echo "check-tidy: no source file to check"
    exit 0
fi

# One file: its findings (and only those) go to out/<n>, its time to out/<n>.s; exit 1 if any.
export tidy build
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
export out
one() {
    local n=$1 f=$2 start=$SECONDS rc=0
    # -Wno-unknown-warning-option: GCC's own warning flags (-Wlogical-op, ...) are in the
    # compile commands; -Wno-error: compiler warnings are GCC's business (-Werror in the build),
    # clang's versions of them would otherwise fail the run.
    "$tidy" -p "$build" --quiet --warnings-as-errors='*' \
        --extra-arg=-Wno-unknown-warning-option --extra-arg=-Wno-error "$f" \
        >"$out/$n" 2>"$out/$n.err" || rc=1
    echo "$((SECONDS - start)) $f" >"$out/$n.s"
    if [ $rc -ne 0 ]; then
        { cat "$out/$n"; grep -v "warnings\{0,1\} generated\|warnings\{0,1\} treated as error" \
            "$out/$n.err" || true; } >"$out/$n.fail"
    fi
    return 0
}
export -f one

echo "check-tidy: ${#files[@]} file(s), $jobs at a time"
start=$SECONDS
for i in "${!files[@]}"; do printf '%s\0%s\0' "$i" "${files[$i]}"; done |
    xargs -0 -n 2 -P "$jobs" bash -c 'one "$1" "$2"' _
bad=0
for i in "${!files[@]}"; do
    if [ -f "$out/$i.fail" ]; then
        bad=$((bad + 1))
        echo "check-tidy: findings in ${files[$i]}:" >&2
        cat "$out/$i.fail" >&2
    fi
done
slowest=$(cat "$out"/*.s | sort -rn | head -3 | awk '{printf "%s%s %s s", sep, $2, $1; sep=", "}')
if [ $bad -gt 0 ]; then
    echo "check-tidy: $bad of ${#files[@]} file(s) have findings ($((SECONDS - start)) s)" >&2
    echo "fix them, or suppress one in place: // NOLINT(<check>): why" >&2
    exit 1
fi
echo "check-tidy: ${#files[@]} file(s) clean in $((SECONDS - start)) s (slowest: $slowest)"
