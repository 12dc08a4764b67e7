<?xml version="1.0" encoding="UTF-8"?>
<!-- ffsr-cosim's shipped Cyclone DDS configuration: localhost only, no multicast.
     Used by every process when CYCLONEDDS_URI is not set (and by `ffsr run`).
     ParticipantIndex auto is required with multicast off (0.10.2 defaults to none, and
     then two processes never find each other); the index cap is raised from 9 to 119, the
     most the port numbering allows (7400 + 250 x domain + 10 + 2 x index stays below the next
     domain's ports), so that 120 participants of one domain fit on one host, every run's
     processes counted together. Each run's processes discover only each other: the runtime
     adds the run's Discovery/Tag (ffsr_RUN_ID) after this file, unless the scenario says
     "runtime": {"discovery": "domain"}. -->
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
      <MaxAutoParticipantIndex>119</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
