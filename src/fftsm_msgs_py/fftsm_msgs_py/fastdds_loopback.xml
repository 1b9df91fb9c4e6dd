<?xml version="1.0" encoding="UTF-8"?>
<!-- The fftsm nodes' default Fast DDS participant profile (fftsm_msgs_py.dds_profile), used
     only when no Fast DDS profile file is set. One change from Fast DDS's defaults: a
     participant announces itself every 0.2 s instead of every 3 s. Fast DDS sometimes misses
     the first exchange between a running participant and a newcomer; the newcomer then
     learns of the other only at its next periodic announcement (docs/recording.md). On
     loopback the extra announcements cost nothing measurable. -->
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
  </profiles>
</dds>
