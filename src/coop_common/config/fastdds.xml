<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for the coop_annr graph (scripts/env.sh exports it as FASTRTPS_DEFAULT_PROFILES_FILE
  unless you already set one). It changes one thing: reliable writers send a heartbeat every 100 ms
  instead of every 3 s. Subscribers acknowledge only on a heartbeat, so every node, which waits at
  exit until its last messages are acknowledged (coop_common.runtime.flush_publishers), exits in
  ~0.1 s instead of up to 3 s. Lost samples are also repaired sooner. Delivery itself is unchanged.
  And a participant that stops announcing itself (a killed process) is gone after 5 s instead of Fast DDS's 20 s
  (announcements every 1 s instead of 3 s): the sim rebinds an arm to a restarted controller only once the old
  one's command writer has left the graph (coop_common.identity.InstanceGate).
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="coop_default_participant" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseDuration><sec>5</sec><nanosec>0</nanosec></leaseDuration>
          <leaseAnnouncement><sec>1</sec><nanosec>0</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
  <publisher profile_name="coop_default_publisher" is_default_profile="true">
    <times>
      <heartbeatPeriod><sec>0</sec><nanosec>100000000</nanosec></heartbeatPeriod>
    </times>
  </publisher>
</profiles>
