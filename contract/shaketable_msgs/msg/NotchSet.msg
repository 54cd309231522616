uint64 effective_cycle
uint64 sequence
uint32 count
uint32 pad
shaketable_msgs/BiquadCoeffs[4] sections
float64[4] centre_hz
