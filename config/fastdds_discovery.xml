<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS profile the experiment (and so `run.py demo`) gives its node processes and its
     monitor when no profile file is set (FASTDDS_/FASTRTPS_DEFAULT_PROFILES_FILE): each
     participant re-announces itself every 0.2 s instead of every 3 s, so two processes whose
     first announcements crossed before both were listening match within 0.2 s, not up to
     3 s later. Nothing else changes: transports, locators and ROS_AUTOMATIC_DISCOVERY_RANGE
     (LOCALHOST) are as without it. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="feeddrive_fast_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>200000000</nanosec></leaseAnnouncement>
          <leaseDuration><sec>10</sec></leaseDuration>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
