#pragma once
// The update engine's I/O layer: a slot or the boot-state area as a byte-addressed device.
// FileIo serves files (the host board, the emulated board) and block devices (a Pi's partitions)
// with pread/pwrite/fsync; SimDisk (sim_disk.h) is the power-cut harness's model of a disk.
// Thread safety: one thread at a time per object.

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "facet/hal/error.h"

namespace facet::firmware::update {

class BlockIo {
 public:
  virtual ~BlockIo() = default;
  virtual const std::string& name() const = 0;  // the path, for messages
  // Reads exactly out.size() bytes at `offset`; bytes past the end of a file read as zero.
  virtual Result<void> read(uint64_t offset, std::span<uint8_t> out) = 0;
  virtual Result<void> write(uint64_t offset, std::span<const uint8_t> bytes) = 0;
  // Everything written so far is durable when this returns.
  virtual Result<void> sync() = 0;
  // Bytes the device can hold: a block device's size, UINT64_MAX for a regular file.
  virtual uint64_t capacity() = 0;
};

// Opens (and with `create`, creates, mode 0644, its folder too) a file or block device.
// Errors name the path.
Result<std::unique_ptr<BlockIo>> open_file_io(const std::string& path, bool create);

}  // namespace facet::firmware::update
