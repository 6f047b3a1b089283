#!/usr/bin/env bash
# Writes two images, neither named output.ppm: no way to tell which one to grade.
printf 'P6\n1 1\n255\n\0\0\0' > first.ppm
printf 'P6\n1 1\n255\n\0\0\0' > second.ppm
