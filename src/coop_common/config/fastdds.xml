<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for the coop_annr graph on one host. scripts/env.sh exports it as FASTRTPS_DEFAULT_PROFILES_FILE
  unless you already set one; leave ROS_AUTOMATIC_DISCOVERY_RANGE unset or SYSTEM_DEFAULT (below). The test session
  and the graph runner choose SYSTEM_DEFAULT for it (coop_common.ddsthreads.local_discovery_range).
  It changes three things.
  Heartbeats: reliable writers send one every 100 ms instead of every 3 s. Subscribers acknowledge only on a
  heartbeat, so every node, which waits at exit until its last messages are acknowledged
  (coop_common.runtime.flush_publishers), exits in ~0.1 s instead of up to 3 s. Lost samples are also repaired sooner.
  Leases: a participant that stops announcing itself (a killed process) is gone after 5 s instead of Fast DDS's 20 s
  (announcements every 1 s instead of 3 s): the sim rebinds an arm to a restarted controller only once the old
  one's command writer has left the graph (coop_common.identity.InstanceGate).
  Transports: UDPv4 on the loopback interface alone, no shared memory and no multicast. Discovery goes to
  127.0.0.1, to the ports of participants 0-31 of the domain, as rmw_fastrtps's LOCALHOST range does. Shared memory
  is left out because Fast DDS 2.14 can leave a process restarted after a SIGKILL matched but deaf: the new
  participant reuses the dead one's port, and a writer that still maps the old segment keeps writing there
  (eProsima/Fast-DDS#5053, #5469). A killed and restarted controller is a fault this graph rides through.
  ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST would add shared memory back: rmw_fastrtps then appends its own SHM and
  UDPv4 transports to these. Any other range leaves the transports and discovery to this file.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>coop_udp</transport_id>
      <type>UDPv4</type>
      <maxInitialPeersRange>32</maxInitialPeersRange>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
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
        <!-- a unicast locator and no multicast one: discovery by the initial peers only -->
        <metatrafficUnicastLocatorList>
          <locator/>
        </metatrafficUnicastLocatorList>
        <initialPeersList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </initialPeersList>
      </builtin>
    </rtps>
  </participant>
  <publisher profile_name="coop_default_publisher" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </publisher>
</profiles>
