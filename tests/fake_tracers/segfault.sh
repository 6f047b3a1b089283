#!/usr/bin/env bash
# Dies of a segmentation fault half-way, as a tracer indexing past a vector would.
echo "parsing $1" >&2
echo "rendering row 17 of 100" >&2
kill -SEGV $$
