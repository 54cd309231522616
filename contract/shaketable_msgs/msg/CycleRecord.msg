uint64 cycle
uint64 publish_ns
uint32 contents
uint32 flags
float64 applied_drive
uint64 drives_tapped
shaketable_msgs/Sensor sensor
shaketable_msgs/Drive drive
