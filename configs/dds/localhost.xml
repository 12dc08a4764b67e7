<?xml version="1.0" encoding="UTF-8"?>
<!-- ffsr-cosim's shipped Cyclone DDS configuration: localhost only, no multicast.
     Used by every process when CYCLONEDDS_URI is not set (and by `ffsr run`).
     ParticipantIndex auto is required with multicast off (0.10.2 defaults to none, and
     then two processes never find each other); the index cap is raised from 9 so that
     several runs of many processes fit on one host. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
