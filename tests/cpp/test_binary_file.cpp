#include "armada/learn/binary_file.hpp"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

using namespace armada;

TEST(BinaryFile, Crc32MatchesTheStandardCheckValueAndContinues) {
  const std::string text = "123456789";
  EXPECT_EQ(crc32(text.data(), text.size()), 0xCBF43926u);  // the CRC-32/ISO-HDLC check value
  const std::uint32_t first = crc32(text.data(), 4);
  EXPECT_EQ(crc32(text.data() + 4, text.size() - 4, first), 0xCBF43926u);
  EXPECT_EQ(crc32(text.data(), 0), 0u);
}

TEST(BinaryFile, AtomicWriteReplacesTheFileAndReadsBack) {
  const std::string path = testing::TempDir() + "armada_binary_file.bin";
  write_file_atomically(path, {1, 2, 3});
  write_file_atomically(path, {4, 5});
  EXPECT_EQ(read_file(path), (std::vector<unsigned char>{4, 5}));
  EXPECT_THROW(read_file(path + ".missing"), std::runtime_error);
  EXPECT_THROW(write_file_atomically("/nonexistent-dir/x.bin", {1}), std::runtime_error);
}
