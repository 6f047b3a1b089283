#!/usr/bin/env bash
# Writes an output.ppm that is not a PPM at all.
echo "this is not an image" > output.ppm
