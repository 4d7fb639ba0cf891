#!/usr/bin/env bash
echo "pipeline bench: not written yet"
