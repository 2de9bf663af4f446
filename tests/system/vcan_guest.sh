# Run inside the vcan guest (bash, chrooted into the host root; tests/system/vcan_vm.py boots it) by
# test_vcan_guest.py, which sets EPG_REPO, EPG_RUN (the writable run folder) and PATH/PYTHONPATH/NUMBA_*:
# `epg monitor` on a real SocketCAN vcan0 (FD, mtu 72) while can-utils' canplayer replays the sample logs
# (converted to candump's .log; the current ramp's as node 4, scored against its truth at the monitor's stop) and
# cansend injects frames the monitor must count and skip; a second node (candump) records the verdict frames, as a
# PLC would hear them. Every step leaves its uptime in $EPG_RUN/marks.
set -u
cd "$EPG_REPO"
R=$EPG_RUN
. tests/system/guest_vcan.sh
: > "$R/marks"
mark start
vcan_up

mark python_bare; python3 -c pass; mark python_bare_done

# A slow link for the verdicts alone (a prio qdisc whose first band, the ids 0x300-0x30F, is a token bucket of one
# classic frame every 16 s with room for one more queued; tc refuses 1bit): of verdicts close together (the windows
# decided at the stop) the third meets a full queue (ENOBUFS), is retried for EPG_CAN_SEND_TIMEOUT_S and counted;
# the waveform frames pass unshaped.
tc qdisc add dev vcan0 root handle 1: prio
tc qdisc add dev vcan0 parent 1:1 handle 10: tbf rate 8bit burst 16 limit 16
tc filter add dev vcan0 parent 1: prio 1 basic match 'canid(sff 0x300:0x7F0)' flowid 1:1
candump -L vcan0,300:7F0 > "$R/plc.log" & plc=$!  # the verdict frames, 0x300-0x30F
start_monitor --truth "$R/ramp.truth.json"

# Every frame heard: the frames counter on the metrics endpoint reaches $1. The monitor falls far behind under
# emulation (seconds per window, the frames waiting in the socket's queue), so this waits long (20 min at most).
wait_frames() {
    local heard end=$((SECONDS + 1200))
    until ((SECONDS > end)); do
        heard=$(exec 3<>/dev/tcp/127.0.0.1/9187; printf 'GET /metrics HTTP/1.0\r\n\r\n' >&3; grep '^epg_can_frames_total' <&3)
        [ "${heard##* }" = "$1.0" ] && return 0
        sleep 1
    done
    echo "the monitor heard ${heard##* } frames of $1"
}

canplayer -I "$R/fd6.log" vcan0=can0 & player=$!
# While it plays: frames the monitor must count by reason and skip (node 5 is on no log; node 1 streams FD).
while read -r frame; do cansend vcan0 "$frame"; done < "$R/inject.txt"
wait $player
canplayer -I "$R/classic.log" vcan0=can0
mark ramp
canplayer -I "$R/ramp.log" vcan0=can0
mark played
wait_frames "$EPG_FRAMES"
mark heard
kill -TERM $mon; wait $mon; echo "monitor exit $?"
mark monitor_done
tc -s qdisc show dev vcan0
sleep 0.5; kill $plc
