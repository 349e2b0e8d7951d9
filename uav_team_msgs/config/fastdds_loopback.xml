<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile of the UAV team stack: every DDS socket on the loopback interface.
  Selected by scripts/env.sh (FASTRTPS_DEFAULT_PROFILES_FILE: what Jazzy's Fast DDS 2.14 reads;
  FASTDDS_DEFAULT_PROFILES_FILE: the name Fast DDS 3 reads). docs/security.md explains it.
  - one UDPv4 transport whitelisted to 127.0.0.1 (unicast sockets bind 127.0.0.1), and shared memory;
    the builtin transports (UDP on every interface) are off;
  - discovery is unicast to 127.0.0.1 (initial peers), no multicast (a multicast socket binds 0.0.0.0).
  To let a team span machines, use a profile that whitelists the team's interface instead
  (UAV_FASTDDS_PROFILE=/path/to/profile.xml before sourcing scripts/env.sh), or none.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>uav_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- unicast discovery probes this many participants per domain on 127.0.0.1 (default 4: a team has dozens) -->
        <maxInitialPeersRange>120</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>uav_shm</transport_id>
        <type>SHM</type>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="uav_team_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>uav_shm</transport_id>
          <transport_id>uav_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator>
              <udpv4>
                <address>127.0.0.1</address>
              </udpv4>
            </locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator>
            <udpv4>
              <address>127.0.0.1</address>
            </udpv4>
          </locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
