# Run inside the vcan guest (bash, chrooted into the host root; tests/system/vcan_vm.py boots it) by
# test_vcan_guest.py, which sets EPG_REPO, EPG_RUN (the writable run folder) and PATH/PYTHONPATH/NUMBA_*:
# `epg monitor` on a real SocketCAN vcan0 (FD, mtu 72) while can-utils' canplayer replays the sample logs
# (converted to candump's .log) and cansend injects frames the monitor must count and skip; a second node
# (candump) records the verdict frames, as a PLC would hear them. Every step leaves its uptime in $EPG_RUN/marks.
set -u
cd "$EPG_REPO"
R=$EPG_RUN
mark() { echo "$1 $(cut -d' ' -f1 /proc/uptime)" >> "$R/marks"; }
: > "$R/marks"
mark start
ip link add dev vcan0 type vcan
ip link set dev vcan0 mtu 72 up  # CAN FD
ip -details link show vcan0
# Room for 32 MB of frames in each socket's receive queue (the kernel default, 208 kB, holds about 200 FD frames:
# 50 ms of a six-channel stream), for a receiver that falls behind while it classifies under emulation.
echo 33554432 > /proc/sys/net/core/rmem_default
echo 33554432 > /proc/sys/net/core/rmem_max

mark python_bare; python3 -c pass; mark python_bare_done

# A slow link for the verdicts alone (a prio qdisc whose first band, the ids 0x300-0x30F, is a token bucket of one
# classic frame every 16 s with room for one more queued; tc refuses 1bit): of verdicts close together (the windows
# decided at the stop) the third meets a full queue (ENOBUFS), is retried for EPG_CAN_SEND_TIMEOUT_S and counted;
# the waveform frames pass unshaped.
tc qdisc add dev vcan0 root handle 1: prio
tc qdisc add dev vcan0 parent 1:1 handle 10: tbf rate 8bit burst 16 limit 16
tc filter add dev vcan0 parent 1: prio 1 basic match 'canid(sff 0x300:0x7F0)' flowid 1:1
candump -L vcan0,300:7F0 > "$R/plc.log" & plc=$!  # the verdict frames, 0x300-0x30F
mark monitor_start
python3 -m epg monitor --bus socketcan:vcan0 --json --metrics-port 9187 > "$R/monitor.out" 2> "$R/monitor.err" &
mon=$!
# Ready when its metrics are served (after the first, probing opening of the bus) and its socket is in the
# kernel's receive list for every id.
ready=0
until ((SECONDS > 1800)); do
    if ! kill -0 $mon 2>/dev/null; then break; fi
    if (exec 3<>/dev/tcp/127.0.0.1/9187) 2>/dev/null && grep -q '^ *vcan0 .* raw$' /proc/net/can/rcvlist_all; then
        ready=1; break
    fi
    sleep 0.1
done
mark monitor_ready
if [ $ready != 1 ]; then echo "the monitor never came up"; cat "$R/monitor.err"; exit 3; fi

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
mark played
wait_frames "$EPG_FRAMES"
mark heard
kill -TERM $mon; wait $mon; echo "monitor exit $?"
mark monitor_done
tc -s qdisc show dev vcan0
sleep 0.5; kill $plc
