uint64 next_cycle
uint64 publish_ns
uint64 gaps
