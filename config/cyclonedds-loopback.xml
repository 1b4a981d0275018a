<?xml version="1.0" encoding="UTF-8"?>
<!-- Loopback-only Cyclone DDS configuration for tests and the demo:
     CYCLONEDDS_URI=file:///path/to/config/cyclonedds-loopback.xml
     No multicast, so discovery goes to the unicast peer localhost; in 0.10.2 that needs
     ParticipantIndex auto, or nothing matches. 32 participants per domain and host
     (ports 7400 + 250 * domain + 10 + 2 * index: keep domain ids below ~230).
     The domain id comes from the fleet configuration or the command line (Id any). -->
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
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <Peers>
        <Peer Address="localhost"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
