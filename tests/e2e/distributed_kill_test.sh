#!/usr/bin/env bash
# Killing an edge of a running distributed rig (docs/distributed.md): the fusion and edge_a
# (k0,k1) run on; edge_b (k2,k3,k4) is killed with SIGKILL at about tick 90 and restarted 3 s
# later on the same capture clock (epoch_s), its tick count starting again at 0. Checks: every
# process but the killed one exits 0; the fused track has one line per capture tick and no stamp
# twice; k0 and k1 miss no group while their edge runs; k2..k4 rejoin and are used again after
# the restart; no tick is filled in as a gap.
#   distributed_kill_test.sh ROOT CLI DOMAIN WORK
set -uo pipefail
ROOT="$1" CLI="$2" DOMAIN="$3" WORK="$4"
FRAMES=300 FPS=30
rm -rf "$WORK"
mkdir -p "$WORK"
G="$ROOT/graphs/distributed"
PIDS=()
cleanup() { for p in "${PIDS[@]}"; do kill -KILL "$p" 2>/dev/null; done; }
trap cleanup EXIT
fail() {
  echo "FAIL: $*" >&2
  for f in "$WORK"/*.log; do echo "--- $f"; tail -20 "$f"; done >&2
  exit 1
}

EPOCH=$(awk -v t="$(date +%s.%N)" 'BEGIN { printf "%.3f", t + 3 }')
EDGE=(--realtime --set "publish.domain_id=$DOMAIN" --set "sim.epoch_s=$EPOCH")
"$CLI" run "$G/fusion.json" -q --set "subscribe.domain_id=$DOMAIN" --set "pose.domain_id=$DOMAIN" \
  --out "$WORK/fusion" >"$WORK/fusion.log" 2>&1 &
FUSION=$!
PIDS+=("$FUSION")
"$CLI" run "$G/edge.json" -q --set cameras=k0,k1 --frames "$FRAMES" "${EDGE[@]}" --out "$WORK/edge_a" \
  >"$WORK/edge_a.log" 2>&1 &
EDGE_A=$!
PIDS+=("$EDGE_A")
"$CLI" run "$G/edge.json" -q --set cameras=k2,k3,k4 --frames "$FRAMES" "${EDGE[@]}" --out "$WORK/edge_b" \
  >"$WORK/edge_b.log" 2>&1 &
EDGE_B=$!
PIDS+=("$EDGE_B")

# Tick 90 is due at EPOCH + 3 s.
sleep "$(awk -v e="$EPOCH" -v t="$(date +%s.%N)" 'BEGIN { d = e + 3 - t; printf "%.3f", (d > 0 ? d : 0) }')"
kill -KILL "$EDGE_B" 2>/dev/null || fail "edge_b ended before it could be killed"
wait "$EDGE_B" 2>/dev/null
echo "killed edge_b at tick ~90"
sleep 3
# The restart joins at the tick due now (about 180) and captures up to the end of edge_a's run.
NOW_TICK=$(awk -v e="$EPOCH" -v t="$(date +%s.%N)" -v f="$FPS" 'BEGIN { printf "%d", (t - e) * f + 1 }')
"$CLI" run "$G/edge.json" -q --set cameras=k2,k3,k4 --frames $((FRAMES - NOW_TICK)) "${EDGE[@]}" \
  --out "$WORK/edge_b2" >"$WORK/edge_b2.log" 2>&1 &
EDGE_B2=$!
PIDS+=("$EDGE_B2")
echo "restarted edge_b at tick ~$NOW_TICK"

wait "$EDGE_A" || fail "edge_a failed"
wait "$EDGE_B2" || fail "the restarted edge_b failed"
wait "$FUSION" || fail "the fusion failed"
PIDS=()

SYNC="$WORK/fusion/subscribe_sync.json"
[ -f "$SYNC" ] || fail "no $SYNC"
cat "$SYNC"
LINES=$(wc -l <"$WORK/fusion/fused.tum")
UNIQUE=$(awk '{ print $1 }' "$WORK/fusion/fused.tum" | sort -u | wc -l)
SPAN=$(awk -v f="$FPS" 'NR == 1 { a = $1 } { b = $1 } END { printf "%d", (b - a) * f + 1.5 }' "$WORK/fusion/fused.tum")
echo "fused.tum: $LINES lines, $UNIQUE distinct stamps, $SPAN capture ticks from the first to the last"
[ "$LINES" -eq "$UNIQUE" ] || fail "fused.tum repeats stamps ($LINES lines, $UNIQUE stamps)"
[ "$LINES" -eq "$SPAN" ] || fail "fused.tum is not one line per capture tick ($LINES lines over $SPAN ticks)"
[ "$LINES" -ge "$FRAMES" ] || fail "fused.tum has only $LINES lines for $FRAMES ticks"
# Counts per camera: jq-free, from the JSON the stage writes (one key per line).
count() {  # camera key
  awk -v cam="\"$1\":" -v key="\"$2\":" '$1 == cam { in_cam = 1 } in_cam && $1 == key { gsub(",", "", $2); print $2; exit }' "$SYNC"
}
# The restarted edge_b cannot stop at edge_a's last tick (it joins at the tick due when it has
# started): the groups after edge_a's end are the only ones k0 and k1 may miss.
for c in k0 k1; do
  [ "$(count "$c" used)" = "$FRAMES" ] || fail "$c was used in $(count "$c" used) groups, not $FRAMES"
  [ "$(count "$c" missing)" = $((LINES - FRAMES)) ] ||
    fail "$c missed $(count "$c" missing) groups although its edge never stopped ($((LINES - FRAMES)) after its end)"
done
for c in k2 k3 k4; do
  used=$(count "$c" used) rejoined=$(count "$c" rejoined)
  [ "${rejoined:-0}" -ge 1 ] || fail "$c did not rejoin after the restart"
  [ "${used:-0}" -ge 150 ] || fail "$c was used in only $used groups"
done
grep -q '"gap_ticks": 0' "$SYNC" || fail "the subscriber filled ticks nobody delivered"
echo "PASS"
