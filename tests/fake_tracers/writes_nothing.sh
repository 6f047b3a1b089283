#!/usr/bin/env bash
# Exits 0 and writes no image at all.
echo "done (but nothing written)" >&2
