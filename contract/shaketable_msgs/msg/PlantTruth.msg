uint64 cycle
uint64 publish_ns
uint32 count
uint32 pad
float64[4] natural_hz
float64[4] zeta
