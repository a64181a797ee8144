<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for nodes on separate network hosts (graph --hosts netns, or real machines; README "Running
  each arm on its own computer"). Use it instead of fastdds.xml:
      export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix coop_common)/share/coop_common/config/fastdds_network.xml
  Why it differs: a reliable reader repairs a lost sample only after the writer's next heartbeat, and in lockstep
  every lost sample stalls the whole loop until it is repaired. fastdds.xml's 100 ms heartbeat made a lockstep run
  with 5 % loss on one arm's link 8x slower than without loss; 10 ms here, and readers answer a heartbeat at once.
  Participants: gone 5 s after their last announcement (every 1 s), as in fastdds.xml.
  Transports: UDPv4 alone, on every interface (no shared memory: it would still connect network namespaces on one
  machine, whose /dev/shm is shared). Discovery: multicast, or ROS_STATIC_PEERS, with ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>coop_udp</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="coop_default_participant" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>coop_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>5</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <publisher profile_name="coop_network_publisher" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>10000000</nanosec></heartbeatPeriod>
      <nackResponseDelay><sec>0</sec><nanosec>0</nanosec></nackResponseDelay>
    </times>
  </publisher>
  <subscriber profile_name="coop_network_subscriber" is_default_profile="true">
    <times>
      <heartbeatResponseDelay><sec>0</sec><nanosec>0</nanosec></heartbeatResponseDelay>
    </times>
  </subscriber>
</profiles>
