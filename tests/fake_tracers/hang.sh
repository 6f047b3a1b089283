#!/usr/bin/env bash
# Never finishes: a child sleep the timeout must kill along with this script.
echo "rendering..." >&2
sleep 300 &
if [ -n "$FAKE_PID_FILE" ]; then echo $! > "$FAKE_PID_FILE"; fi
wait
