<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS configuration for fleetmpc processes that must match default ROS 2 nodes on the
     same host (a ROS 2 mocap node publishing PoseStamped, a ROS 2 driver reading cmd_vel):
     CYCLONEDDS_URI=file:///path/to/config/cyclonedds-ros2-host.xml
     A Fast DDS participant set up as rmw_fastrtps does by default announces only its
     non-loopback address, so a Cyclone restricted to 127.0.0.1 (cyclonedds-loopback.xml) never
     matches it and logs nothing. Cyclone's own interface choice and multicast (no Interfaces,
     no AllowMulticast here), plus participant index auto and a localhost peer, matched every
     ROS 2 set-up tried (default, ROS_LOCALHOST_ONLY, LOCALHOST discovery range; a Fast DDS 2.9
     reader set up as rmw_fastrtps received every Twist; NOTES.md of the project's set-up).
     Not for the tests: they must stay on loopback. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>32</MaxAutoParticipantIndex>
      <Peers>
        <Peer Address="localhost"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
