uint64 cycle
uint64 publish_ns
uint32 kind
uint32 pad
float64 value
float64 limit
uint8[32] signal
