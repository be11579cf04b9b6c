<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the processes a lockstep hydro launch starts
  (FASTRTPS_DEFAULT_PROFILES_FILE, unless the user set one): reliable writers send their
  heartbeat every 0.1 s, not every 3 s. Not in realtime: there a sample repaired sooner after
  a link break is a stale measurement acted on.

  A reliable reader acknowledges, and asks for a lost sample again, when its writer's heartbeat
  comes. With 3 s, a stopping node waited 0.8-1.7 s per launch for the acknowledgement of its
  last steps (measured 2026-12-22: 0.09 s with this profile), and a sample lost on the wire
  (a link break) came back only at the next heartbeat. Nothing else is changed: rmw_fastrtps
  applies the ROS QoS (history, depth, reliability, durability) over this default.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="hydro_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
