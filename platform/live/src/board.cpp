#include "sparsecap/live/board.h"

#include <cerrno>
#include <cstring>

#include <sched.h>
#include <sys/mman.h>

namespace sparsecap::live {

std::string lock_memory() {
  if (::mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    return std::string("mlockall: ") + std::strerror(errno) + " (needs CAP_IPC_LOCK or a large enough RLIMIT_MEMLOCK)";
  }
  return "";
}

std::string set_fifo_priority(int priority) {
  sched_param param{};
  param.sched_priority = priority;
  if (::sched_setscheduler(0, SCHED_FIFO, &param) != 0) {
    return "SCHED_FIFO priority " + std::to_string(priority) + ": " + std::strerror(errno) +
           " (needs CAP_SYS_NICE or RLIMIT_RTPRIO)";
  }
  return "";
}

std::string pin_to_cpu(int cpu) {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(cpu, &set);
  if (::sched_setaffinity(0, sizeof set, &set) != 0) return "CPU " + std::to_string(cpu) + ": " + std::strerror(errno);
  return "";
}

}  // namespace sparsecap::live
