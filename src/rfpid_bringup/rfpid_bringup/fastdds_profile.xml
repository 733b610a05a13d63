<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile the launcher gives every node of a graph (FASTRTPS_DEFAULT_PROFILES_FILE,
     unless the user set one). A reliable writer announces what it holds every heartbeat period,
     and a reader that missed a sample (a recorder starved of CPU or frozen) asks for it only
     then: 100 ms instead of Fast DDS's 3 s lets a recording complete within a fraction of a
     second of the flight's end. Everything else stays as ROS 2's QoS sets it. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="rfpid_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
