#!/usr/bin/env bash
# Time this checkout's test suite against the one of an earlier commit, on this machine, one after the other.
#
# Usage: scripts/suite_against.sh REV [WORK_DIR]
#
# 1. REV's whole suite, as its own `scripts/run_tests.sh` runs it, in a clone of REV with a venv of its own
#    (`make setup` there; WORK_DIR, default a new folder under /tmp, holds the clone and the logs);
# 2. this checkout's pytest on the tests both suites have (the node ids that both collections list), as
#    this checkout's `scripts/run_tests.sh` runs it;
# 3. this checkout's whole suite.
# Each line it prints gives the tests and the seconds pytest reports; run it on an idle machine (or under
# the same load throughout): the three runs share it one after the other. The ROS tests of each run get
# a domain of their own (ROS_DOMAIN_ID, as the suite's script derives it).
set -euo pipefail
rev="${1:?usage: scripts/suite_against.sh REV [WORK_DIR]}"
cd "$(dirname "$0")/.."
here="$PWD"
git rev-parse -q --verify "$rev^{commit}" > /dev/null || { echo "error: $rev is no commit of this repository" >&2; exit 2; }
work="${2:-$(mktemp -d /tmp/suite-against-XXXXXX)}"
mkdir -p "$work"
echo "suite against $rev: work folder $work"

if [ ! -d "$work/rev" ]; then
    git clone -q "$here" "$work/rev"
fi
git -C "$work/rev" checkout -q "$rev"
make -C "$work/rev" setup > "$work/rev-setup.log" 2>&1 || { tail -n 20 "$work/rev-setup.log"; exit 1; }
make setup > "$work/setup.log" 2>&1 || { tail -n 20 "$work/setup.log"; exit 1; }

collect() {  # the node ids a checkout's suite collects, one per line
    (cd "$1" && ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST .venv/bin/python -m pytest --collect-only -q \
        -p no:cacheprovider 2>/dev/null | grep "::" | sort)
}
collect "$work/rev" > "$work/ids-rev.txt"
collect "$here" > "$work/ids-here.txt"
comm -12 "$work/ids-rev.txt" "$work/ids-here.txt" > "$work/ids-both.txt"
if [ ! -s "$work/ids-both.txt" ]; then  # an empty list would make pytest run the whole suite instead
    echo "error: no test ids in common (collections in $work/ids-rev.txt and $work/ids-here.txt)" >&2
    exit 1
fi

summary() {  # "<label>: <pytest's last line>", or the log's last line where pytest did not get that far
    local line
    line="$(grep -E '(passed|failed|error).* in [0-9.]+s' "$2" | tail -n 1 | tr -d '=' | sed 's/^ *//')"
    echo "$1: ${line:-did not run: $(tail -n 1 "$2") (log: $2)}"
}
status=0
(cd "$work/rev" && scripts/run_tests.sh -q -p no:cacheprovider) > "$work/suite-rev.log" 2>&1 || status=1
summary "$rev, its whole suite ($(wc -l < "$work/ids-rev.txt") tests)" "$work/suite-rev.log"
scripts/run_tests.sh -q -p no:cacheprovider "@$work/ids-both.txt" > "$work/suite-both.log" 2>&1 || status=1
summary "this checkout, the $(wc -l < "$work/ids-both.txt") tests both have" "$work/suite-both.log"
scripts/run_tests.sh -q -p no:cacheprovider > "$work/suite-here.log" 2>&1 || status=1
summary "this checkout, its whole suite ($(wc -l < "$work/ids-here.txt") tests)" "$work/suite-here.log"
[ "$status" -eq 0 ] || echo "a run failed: see the logs in $work" >&2
exit "$status"
