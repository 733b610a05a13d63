<?xml version="1.0" encoding="UTF-8"?>
<!-- Fast DDS profile the launcher gives every node of a graph (FASTRTPS_DEFAULT_PROFILES_FILE,
     unless the user set one). Everything not set here stays as ROS 2's QoS and Fast DDS set it.

     Writers: a reliable writer announces what it holds every heartbeat period, and a reader that
     missed a sample (a recorder starved of CPU or frozen) asks for it only then: 100 ms instead
     of Fast DDS's 3 s lets a recording complete within a fraction of a second of the flight's end.

     Transports: the built-in pair (shared memory on this host, UDPv4 beyond it), with the shared
     memory port's health check at 10 s instead of 1 s. Each process watches the ports it sends
     to and marks one "not ok" when its reader has not taken anything for that long; a reader
     that is merely stopped (SIGSTOP, a CPU-starved process, a debugger) then never again gets
     that writer's samples, repairs included. 10 s outlasts any stall the graph survives. -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>rfpid_shm</transport_id>
        <type>SHM</type>
        <healthy_check_timeout_ms>10000</healthy_check_timeout_ms>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>rfpid_udp</transport_id>
        <type>UDPv4</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="rfpid_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>rfpid_shm</transport_id>
          <transport_id>rfpid_udp</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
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
