uint64 publish_ns
uint64 cycle
uint32 kind
uint32 pad
float64 value
float64 limit
uint8[32] signal
