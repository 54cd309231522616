uint64 cycle
uint64 publish_ns
uint64 drive_publish_ns
shaketable_msgs/NotchSet set
