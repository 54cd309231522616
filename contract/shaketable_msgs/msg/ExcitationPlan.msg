uint64 effective_cycle
uint32 count
uint32 pad
shaketable_msgs/ExcitationComponent[64] components
