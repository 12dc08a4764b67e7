#!/bin/sh
# Entry point of the ffsr-cosim image: writes the Cyclone DDS configuration, then runs the
# command (ffsr-plant, ffsr-orchestrator, ffsr-controller or ffsr ...).
#
#   FFSR_PEERS="plant orchestrator c-joint-pd ..."  names of every container of the run:
#       waits (FFSR_PEER_WAIT_S, default 60 s) until each resolves, then writes the peer list
#       of docker/cyclonedds.xml (unicast discovery, no multicast).
#   no FFSR_PEERS: the localhost-only configuration (every process in this container).
#   CYCLONEDDS_URI set to anything else: used as given, nothing is written.
set -eu
generated=/tmp/ffsr-cyclonedds.xml
if [ "${CYCLONEDDS_URI:-}" = "file://$generated" ]; then
  if [ -n "${FFSR_PEERS:-}" ]; then
    wait_s="${FFSR_PEER_WAIT_S:-60}"
    deadline=$(( $(date +%s) + wait_s ))
    peers=""
    for name in $FFSR_PEERS; do
      while :; do
        # first IPv4 address of the name, from the compose network's DNS
        addr="$(getent ahostsv4 "$name" 2>/dev/null | head -n 1 | cut -d' ' -f1)" || addr=""
        [ -n "$addr" ] && break
        if [ "$(date +%s)" -ge "$deadline" ]; then
          echo "ffsr entrypoint: peer \"$name\" did not resolve within ${wait_s} s (FFSR_PEERS=\"$FFSR_PEERS\")" >&2
          exit 1
        fi
        sleep 0.2
      done
      peers="$peers<Peer address=\"$addr\"/>"
      echo "ffsr entrypoint: peer $name = $addr" >&2
    done
    sed "s|<!--PEERS-->|$peers|" /opt/ffsr/docker/cyclonedds.xml > "$generated"
  else
    cp /opt/ffsr/configs/dds/localhost.xml "$generated"
  fi
fi
exec "$@"
