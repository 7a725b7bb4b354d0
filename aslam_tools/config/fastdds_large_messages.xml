<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for aslam: shared-memory segments big enough for a 1000x1000 map (1 MB) and
  large UDP socket buffers. With Fast DDS defaults (512 kB SHM segments) every 1 MB map goes out
  as a UDP burst, and best-effort /scan samples sent meanwhile are lost by every subscriber
  (recorder, bridge, SLAM). Use it for every process of the stack:
    export FASTRTPS_DEFAULT_PROFILES_FILE=$(ros2 pkg prefix aslam_tools)/share/aslam_tools/config/fastdds_large_messages.xml
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>aslam_shm</transport_id>
      <type>SHM</type>
      <segment_size>16777216</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>aslam_udp</transport_id>
      <type>UDPv4</type>
      <sendBufferSize>8388608</sendBufferSize>
      <receiveBufferSize>8388608</receiveBufferSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="aslam_large_messages" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>aslam_shm</transport_id>
        <transport_id>aslam_udp</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
