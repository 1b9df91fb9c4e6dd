<?xml version="1.0" encoding="UTF-8"?>
<!-- The fftsm nodes' default Fast DDS profiles (fftsm_msgs_py.dds_profile), used only when
     no Fast DDS profile file is set. Two changes from Fast DDS's defaults:
     - a participant announces itself every 0.2 s instead of every 3 s. Fast DDS sometimes
       misses the first exchange between a running participant and a newcomer; the newcomer
       then learns of the other only at its next periodic announcement (docs/recording.md).
     - a reliable writer's periodic heartbeat comes every 0.1 s instead of every 3 s. A node
       that ends waits for its last message to be acknowledged (the simulator's final
       status, the controller's zero command), and Fast DDS asks its readers for the
       acknowledgement only at that heartbeat: the simulator waited out its 2 s at the end
       of every run (docs/performance.md). While a writer publishes, each write restarts
       that timer, so a 1 kHz topic sends no more heartbeats than before.
     On loopback neither costs anything measurable. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <participant profile_name="fftsm_loopback" is_default_profile="true">
      <rtps>
        <builtin>
          <discovery_config>
            <leaseAnnouncement>
              <sec>0</sec>
              <nanosec>200000000</nanosec>
            </leaseAnnouncement>
          </discovery_config>
        </builtin>
      </rtps>
    </participant>
    <data_writer profile_name="fftsm_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
