"""ROS 2 over Zenoh without ROS: rmw_zenoh's wire conventions and the standard message types.

:mod:`.graph` names keys and liveliness tokens as rmw_zenoh does, :mod:`.attachment`
packs the 33 bytes every rmw_zenoh sample carries, :mod:`.types` turns antnav's
quantities into the CDR of the standard ROS 2 messages and back (``rosbags``' type
store).  What was checked against what is in ``tests/ros2/``: golden values from
rmw_zenoh's design document and from rosbags' Jazzy store, and an independent
rmw_zenoh peer.  Follows rmw_zenoh's conventions; not yet run against a ROS 2
installation.
"""
