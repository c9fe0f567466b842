// Checked binary files: a CRC-32 over the contents and writes that replace a file atomically
// (policy files and replay-buffer snapshots; part of the core: no libtorch).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace armada {

/// CRC-32 (IEEE 802.3, as zlib's crc32) of `n` bytes, continuing from `crc` (0 to start).
std::uint32_t crc32(const void* data, std::size_t n, std::uint32_t crc = 0);

/// Writes `bytes` to `path` through a temporary file in the same directory and a rename, so a
/// reader sees the old file or the new one, never a partial one. Throws std::runtime_error
/// naming the path when it cannot write.
void write_file_atomically(const std::string& path, const std::vector<unsigned char>& bytes);

/// The whole contents of `path`. Throws std::runtime_error naming the path when it cannot read.
std::vector<unsigned char> read_file(const std::string& path);

}  // namespace armada
