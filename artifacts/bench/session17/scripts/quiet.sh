#!/bin/bash
# quiet.sh CMD...: run CMD with the background training paused (SIGSTOP), resumed afterwards
P=$(pgrep -f "srefiner train-refiner" | tr '\n' ' ')
[ -n "$P" ] && kill -STOP $P
"$@"; rc=$?
[ -n "$P" ] && kill -CONT $P
exit $rc
