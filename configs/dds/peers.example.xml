<?xml version="1.0" encoding="UTF-8"?>
<!-- Template: ffsr-cosim's Cyclone DDS configuration for ONE run spread over SEVERAL hosts.
     Copy it to every host, change the two marked places, and start every process with
       CYCLONEDDS_URI=file:///path/to/this.xml
     (or write it with scripts/dds_peers.sh, which takes this host's address and the peers).

     - No multicast: discovery is unicast to the Peers list. List every host of the run,
       this one included (a process finds the other processes of its own host that way).
     - ParticipantIndex auto is required with multicast off (0.10.2 defaults to none, and then
       two processes never find each other). MaxAutoParticipantIndex bounds how many processes
       one host may run on the domain: raise it if a host runs more than 10.
     - Every host uses the same domain id (the scenario's runtime.domain_id, 0 by default; the
       domain of this file is "any", so the scenario decides), and every process of the run gets
       the same run id R (the DDS partition is ffsr_run_R, so other runs on the same domain
       never mix with it).
     - Between the hosts, open the UDP ports 7400 + 250*D + 10 + 2*i and 7400 + 250*D + 11 + 2*i
       (D the domain id, i = 0..MaxAutoParticipantIndex): for domain 0 and 9, UDP 7410-7429.
     The addresses below are documentation examples (TEST-NET-1): replace them. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <!-- (1) this host's address on the network the other hosts share -->
        <NetworkInterface address="192.0.2.11"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>9</MaxAutoParticipantIndex>
      <Peers>
        <!-- (2) every host of the run: plant, orchestrator, controllers -->
        <Peer address="192.0.2.11"/>
        <Peer address="192.0.2.12"/>
        <Peer address="192.0.2.13"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
