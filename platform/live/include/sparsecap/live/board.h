// Real-time settings of the board for the capture process: locked memory, a SCHED_FIFO
// priority, CPU affinity. Each returns "" or a message; the caller decides whether a failure
// is a warning (memory locking without the privilege) or an error (an explicit request).
#pragma once

#include <string>

namespace sparsecap::live {

/// mlockall(MCL_CURRENT | MCL_FUTURE): no page of the process is swapped out or paged in late.
std::string lock_memory();
/// SCHED_FIFO at priority (1..99) for the calling thread.
std::string set_fifo_priority(int priority);
/// Pins the calling thread to one CPU.
std::string pin_to_cpu(int cpu);

}  // namespace sparsecap::live
