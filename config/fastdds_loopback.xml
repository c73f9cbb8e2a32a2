<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile that keeps every piaug_nav participant on this machine: shared memory with
  a 32 MiB segment (large Image/PointCloud2 messages without loss, ROS_ENV.md) plus UDPv4
  restricted to 127.0.0.1, and no built-in transports. Used by the tests, CI, demos and
  benchmarks together with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST. A vehicle deployment
  uses its own profile and discovery range.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>piaug_shm</transport_id>
      <type>SHM</type>
      <segment_size>33554432</segment_size>
    </transport_descriptor>
    <transport_descriptor>
      <transport_id>piaug_udp_loopback</transport_id>
      <type>UDPv4</type>
      <interfaceWhiteList>
        <address>127.0.0.1</address>
      </interfaceWhiteList>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="piaug_loopback" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>piaug_shm</transport_id>
        <transport_id>piaug_udp_loopback</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
