// The IS-900 emulator's serial port: a pseudo-terminal whose slave side a driver opens through
// a symlink as if it were /dev/ttyS0, and the loop that moves bytes between it and an
// Is900Emulator in real time. POSIX (Linux) only; throws std::runtime_error on I/O errors.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <string>

#include "sparsecap/is900_emulator/is900_emulator.h"

namespace sparsecap::emu {

/// A pty: the emulator owns the master side; the slave side is set raw (no CR/LF translation,
/// no echo, no flow control) and reachable at link_path. The emulator keeps the slave open too,
/// so a driver may open and close it any number of times and its settings persist.
class PtyLink {
 public:
  /// Opens the pty and creates the symlink, replacing a symlink already there (a stale one of
  /// an earlier run); refuses any other existing file.
  explicit PtyLink(std::filesystem::path link_path);
  /// Removes the symlink (when it still points at this pty) and closes both sides.
  ~PtyLink();
  PtyLink(const PtyLink&) = delete;
  PtyLink& operator=(const PtyLink&) = delete;

  int master_fd() const { return master_; }
  const std::string& slave_name() const { return slave_name_; }
  const std::filesystem::path& link_path() const { return link_; }
  /// Bytes written to the slave side that nobody has read yet.
  int unread_bytes() const;
  /// Drops them (a serial FIFO overrun while no driver reads).
  void drop_unread();

 private:
  std::filesystem::path link_;
  std::string slave_name_;
  int master_ = -1;
  int slave_ = -1;
};

struct LoopStats {
  std::uint64_t bytes_written = 0;
  std::uint64_t bytes_dropped = 0;  ///< not taken by the pty or dropped unread (no driver reading)
  std::uint64_t bytes_read = 0;
};

struct LoopOptions {
  /// Longest wait between two runs of the emulator, seconds.
  double tick_s = 0.001;
  /// Unread bytes on the slave side beyond this are dropped (nobody reads the port).
  int max_unread_bytes = 2048;
};

/// One turn of the loop at emulator time now_s, without waiting: the host's bytes waiting on the
/// master go to the emulator, then what it sends by now_s goes out in one write() (unread bytes
/// beyond options.max_unread_bytes dropped first). For a caller that runs the loop itself, e.g.
/// around a driver's transport calls where no thread can be started. Adds to *stats.
void pump_emulator(Is900Emulator& emulator, PtyLink& link, double now_s, const LoopOptions& options, LoopStats* stats);

/// Runs emulator on link in real time (emulator time 0 = the call) until stop is set or the
/// emulator has finished: pump_emulator() whenever the host sent bytes or a tick passed.
/// Returns what it moved.
LoopStats run_emulator_loop(Is900Emulator& emulator, PtyLink& link, const std::atomic<bool>& stop,
                            const LoopOptions& options = {});

}  // namespace sparsecap::emu
