<?xml version="1.0" encoding="UTF-8"?>
<!--
  The stage cell's Fast DDS participant profile (stage_cell.launch.domain.DISCOVERY_PROFILE): Fast DDS's
  defaults but for the period of a participant's discovery announcements, 3 s there, 0.2 s here.

  With discovery on localhost only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST: no multicast), a participant
  that starts learns of one that was already there from that one's periodic announcement, so a service
  of a node that starts after the command's client (a cell's ~/move, ~/start) was found 0 to 2.5 s after
  it existed (measured on this machine, six of ten times above 1.7 s); with 0.2 s, within 0.2 s. A
  participant then sends a small packet to its peers five times a second.
  A user's own FASTRTPS_DEFAULT_PROFILES_FILE or FASTDDS_DEFAULT_PROFILES_FILE replaces this file.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="stage_cell_discovery" is_default_profile="true">
    <rtps>
      <builtin>
        <discovery_config>
          <leaseAnnouncement><sec>0</sec><nanosec>200000000</nanosec></leaseAnnouncement>
        </discovery_config>
      </builtin>
    </rtps>
  </participant>
</profiles>
