<?xml version="1.0" encoding="UTF-8"?>
<!-- Loopback-only Cyclone DDS configuration for tests and the demo:
     CYCLONEDDS_URI=file:///path/to/config/cyclonedds-loopback.xml
     No multicast, so discovery goes to the unicast peer localhost; in 0.10.2 that needs
     ParticipantIndex auto, or nothing matches. 32 participants per domain and host
     (ports 7400 + 250 * domain + 10 + 2 * index: domain ids 0-230, as service.domain_id allows).
     The domain id comes from the fleet configuration or the command line (Id any).
     Latency (README "Service (DDS)"): no setting here is needed, and none measured better.
     User data is already delivered synchronously on the receive thread: the defaults
     Internal/SynchronousDeliveryPriorityThreshold 0 and Internal/SynchronousDeliveryLatencyBound
     inf admit every writer (transport priority 0, latency budget 0); seen in Cyclone 0.10.2 here:
     the state reader's listener runs on thread recvUC, not on dq.user. Setting
     Internal/MultipleReceiveThreads false (one receive thread for every socket) made the p50 no
     better (700-1060 us against 660-920 us; 10 drones at 10 Hz, SCHED_FIFO). Write batching is
     set per writer in the code (commands, simulated states; dds_write_flush after each set), not
     here: Internal/WriteBatch would batch every writer of every process, and no client flushes. -->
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
