<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS configuration of the containers (docker/compose.yaml): one process per
     container, each container its own network namespace on the compose project's network,
     NO multicast: discovery is unicast to an explicit peer list.

     This file is a template. At container start docker/entrypoint.sh replaces the PEERS
     marker with one Peer element per name in FFSR_PEERS (the compose service names of the
     run, resolved to their addresses by the compose network's DNS; it waits until every name
     resolves, so the start order of the containers does not matter) and writes the result to
     /tmp/ffsr-cyclonedds.xml, which CYCLONEDDS_URI names. Without FFSR_PEERS the container
     uses the project's localhost-only configuration (configs/dds/localhost.xml) instead.

     The interface is chosen by Cyclone (the container's one non-loopback interface).
     ParticipantIndex auto is required with multicast off (0.10.2 defaults to none); each
     container holds one participant, so a small index range keeps the unicast discovery
     traffic (peers x indices) low while leaving room for an `ffsr ctl` run with `exec`. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface autodetermine="true"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>9</MaxAutoParticipantIndex>
      <Peers>
        <!--PEERS-->
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
