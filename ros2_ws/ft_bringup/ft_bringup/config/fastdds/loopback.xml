<?xml version="1.0" encoding="UTF-8" ?>
<!-- The project's Fast DDS profile: every process it starts binds and discovers on loopback only.
     Transports: shared memory (the data path between processes of this machine) and UDPv4 on
     127.0.0.1 only; no builtin transports (they bind 0.0.0.0 and every interface), no multicast:
     discovery goes to the localhost unicast peers (the well-known ports of the domain's participants).
     `ft ... --network open` starts the processes without this profile (Fast DDS's defaults). -->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>ft_shm</transport_id>
        <type>SHM</type>
        <maxInitialPeersRange>64</maxInitialPeersRange>
      </transport_descriptor>
      <transport_descriptor>
        <transport_id>ft_udp_loopback</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>64</maxInitialPeersRange>
        <interfaceWhiteList>
          <address>127.0.0.1</address>
        </interfaceWhiteList>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="ft_loopback" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>ft_shm</transport_id>
          <transport_id>ft_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
          </initialPeersList>
        </builtin>
        <defaultUnicastLocatorList>
          <locator><udpv4><address>127.0.0.1</address></udpv4></locator>
        </defaultUnicastLocatorList>
      </rtps>
    </participant>
  </profiles>
</dds>
