<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS participant profile for a graph across hosts (docs/MULTI_HOST.md):
  UDPv4 only (no shared memory: hosts do not share one), and non-blocking sends.
  Fast DDS sends with blocking sockets by default: when a peer's cable is pulled, the
  datagrams to it wait in the kernel for an ARP answer that never comes and fill the
  socket's send buffer, and every publish() of the arm-side process then blocks (the
  stand-in driver fell from 200 to 26 ticks/s while its controller and recorder were
  unreachable; tests/bench: bench/bench_multihost.py). With non_blocking_send a datagram
  that does not fit is dropped instead; DDS reliability repairs what it must.
  Use: export FASTRTPS_DEFAULT_PROFILES_FILE=/path/to/fastdds_multihost.xml on every host.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>udpv4_nonblocking</transport_id>
        <type>UDPv4</type>
        <non_blocking_send>true</non_blocking_send>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="twolink_multihost" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>udpv4_nonblocking</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>
  </profiles>
</dds>
