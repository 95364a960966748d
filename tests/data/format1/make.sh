#!/usr/bin/env bash
# How tests/data/format1/db was made: the two studies swept by the drillctl of commit
# f761749 (format version 1: no format_version key), in a checkout of that commit.
#   git worktree add /tmp/f761749 f761749
#   tests/data/format1/make.sh /tmp/f761749        (from the repository root)
set -euo pipefail
old=${1:?the checkout of commit f761749}
py=${PYTHON:-.venv/bin/python}
here=$(cd "$(dirname "$0")" && pwd)
cd "$here"
rm -rf db
PYTHONPATH="$old" "$py" -m drillctl sweep grid.toml --db db --jobs 1 --batch-size 4
PYTHONPATH="$old" "$py" -m drillctl sweep plan.toml --db db --jobs 1 --batch-size 2
rm -rf db/locks   # the lock files name the host and pid that swept; created on demand
