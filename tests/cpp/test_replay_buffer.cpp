#include "armada/learn/replay_buffer.hpp"

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <map>
#include <stdexcept>

using namespace armada;

namespace {
// A transition whose every float encodes its id, so a sample can be checked against it.
struct Maker {
  int E = 3;
  std::vector<float> obs(int id, int len) const { return std::vector<float>(len * E, static_cast<float>(id)); }
};
}  // namespace

TEST(SequenceReplayBuffer, SamplesReturnStoredTransitionsUnpaddedInMemory) {
  SequenceReplayBuffer buf(100, 1000, 3, 2);
  Maker m;
  for (int id = 1; id <= 10; ++id) {
    const auto o = m.obs(id, 1 + id % 4), n = m.obs(-id, 1 + (id + 1) % 4);
    const double action[2] = {static_cast<double>(id), 0.5};
    buf.add(o.data(), 1 + id % 4, action, 0.1 * id, n.data(), 1 + (id + 1) % 4, id % 3 == 0);
  }
  EXPECT_EQ(buf.size(), 10);
  long elements = 0;
  for (int id = 1; id <= 10; ++id) elements += 2 + id % 4 + (id + 1) % 4;
  EXPECT_EQ(buf.elements(), elements);  // exactly the sequence lengths: no padding
  std::mt19937_64 rng(1);
  const int B = 64, S = 4;
  std::vector<float> obs(B * S * 3), next(B * S * 3), actions(B * 2), rewards(B), terminal(B);
  std::vector<std::int32_t> len(B), next_len(B);
  const int longest = buf.sample(B, rng, S, obs.data(), len.data(), actions.data(), rewards.data(), next.data(),
                                 next_len.data(), terminal.data());
  EXPECT_LE(longest, 4);
  for (int b = 0; b < B; ++b) {
    const int id = static_cast<int>(actions[b * 2]);
    ASSERT_GE(id, 1);
    EXPECT_EQ(len[b], 1 + id % 4);
    EXPECT_EQ(next_len[b], 1 + (id + 1) % 4);
    EXPECT_FLOAT_EQ(rewards[b], 0.1f * id);
    EXPECT_EQ(terminal[b], id % 3 == 0 ? 1.0f : 0.0f);
    for (int k = 0; k < S * 3; ++k) {
      EXPECT_EQ(obs[b * S * 3 + k], k < len[b] * 3 ? static_cast<float>(id) : 0.0f);
      EXPECT_EQ(next[b * S * 3 + k], k < next_len[b] * 3 ? static_cast<float>(-id) : 0.0f);
    }
  }
}

TEST(SequenceReplayBuffer, EvictsTheOldestWhenEitherCapacityIsReached) {
  SequenceReplayBuffer buf(8, 40, 3, 2);
  Maker m;
  std::mt19937_64 rng(2);
  for (int id = 1; id <= 200; ++id) {
    const int len = 1 + id % 5;
    const auto o = m.obs(id, len);
    const double action[2] = {static_cast<double>(id), 0};
    buf.add(o.data(), len, action, 0, o.data(), len, false);
    EXPECT_LE(buf.size(), 8);
    EXPECT_LE(buf.elements(), 40);
    // Every sampled transition is intact and among the most recent ones.
    std::vector<float> obs(16 * 5 * 3), next(16 * 5 * 3), actions(32), rewards(16), terminal(16);
    std::vector<std::int32_t> l(16), nl(16);
    buf.sample(16, rng, 5, obs.data(), l.data(), actions.data(), rewards.data(), next.data(), nl.data(), terminal.data());
    for (int b = 0; b < 16; ++b) {
      const int got = static_cast<int>(actions[b * 2]);
      ASSERT_GT(got, id - 8);
      ASSERT_EQ(l[b], 1 + got % 5);
      for (int k = 0; k < l[b] * 3; ++k) ASSERT_EQ(obs[b * 15 + k], static_cast<float>(got)) << "id " << got;
    }
  }
}

TEST(SequenceReplayBuffer, BatchAddSkipsEmptySlotsAndBadInputThrows) {
  SequenceReplayBuffer buf(10, 100, 3, 2);
  std::vector<float> obs(3 * 2 * 3, 1.0f), next(3 * 2 * 3, 2.0f);
  std::vector<std::int32_t> len{2, 0, 1}, next_len{1, 1, 0};
  std::vector<double> actions(6, 0.0), rewards(3, 1.0);
  std::vector<std::uint8_t> terminal(3, 0);
  EXPECT_EQ(buf.add_batch(obs.data(), len.data(), 3, 2, actions.data(), rewards.data(), next.data(), next_len.data(),
                          terminal.data()),
            1);
  EXPECT_EQ(buf.size(), 1);
  // A length past the sequence capacity (2) would read past its slot's row: the batch is refused
  // whole (the ASan build found the read through the Python binding).
  std::vector<std::int32_t> too_long{1, 3, 1};
  EXPECT_THROW(buf.add_batch(obs.data(), too_long.data(), 3, 2, actions.data(), rewards.data(), next.data(),
                             next_len.data(), terminal.data()),
               std::invalid_argument);
  EXPECT_THROW(buf.add_batch(obs.data(), len.data(), 3, 2, actions.data(), rewards.data(), next.data(),
                             too_long.data(), terminal.data()),
               std::invalid_argument);
  EXPECT_EQ(buf.size(), 1);
  EXPECT_THROW(SequenceReplayBuffer(0, 10), std::invalid_argument);
  SequenceReplayBuffer empty(4, 10, 3, 2);
  std::mt19937_64 rng(0);
  EXPECT_THROW(empty.sample(1, rng, 2, obs.data(), len.data(), nullptr, nullptr, next.data(), next_len.data(), nullptr),
               std::logic_error);
}

TEST(SequenceReplayBuffer, SaveAndLoadRestoreEveryTransitionInOrder) {
  SequenceReplayBuffer buf(5, 40, 3, 2);
  Maker m;
  for (int id = 1; id <= 8; ++id) {  // 8 into 5 slots: the first three are evicted
    const auto o = m.obs(id, 1 + id % 3), n = m.obs(-id, 1 + (id + 1) % 3);
    const double action[2] = {static_cast<double>(id), -0.25};
    buf.add(o.data(), 1 + id % 3, action, 0.5 * id, n.data(), 1 + (id + 1) % 3, id % 2 == 0);
  }
  const std::string path = testing::TempDir() + "armada_buffer_test.bin";
  buf.save(path);
  SequenceReplayBuffer loaded(5, 40, 3, 2);
  loaded.load(path);
  ASSERT_EQ(loaded.size(), buf.size());
  EXPECT_EQ(loaded.elements(), buf.elements());
  // Same contents: the same seeded sample from both.
  const int B = 32, S = 3;
  auto draw = [&](const SequenceReplayBuffer& b) {
    std::mt19937_64 rng(7);
    std::vector<float> obs(B * S * 3), next(B * S * 3), actions(B * 2), rewards(B), terminal(B);
    std::vector<std::int32_t> len(B), next_len(B);
    b.sample(B, rng, S, obs.data(), len.data(), actions.data(), rewards.data(), next.data(), next_len.data(),
             terminal.data());
    std::vector<float> all = obs;
    all.insert(all.end(), next.begin(), next.end());
    all.insert(all.end(), actions.begin(), actions.end());
    all.insert(all.end(), rewards.begin(), rewards.end());
    all.insert(all.end(), terminal.begin(), terminal.end());
    for (int k = 0; k < B; ++k) all.push_back(static_cast<float>(len[k] * 10 + next_len[k]));
    return all;
  };
  EXPECT_EQ(draw(loaded), draw(buf));
  // A smaller buffer keeps the newest.
  SequenceReplayBuffer small(2, 40, 3, 2);
  small.load(path);
  EXPECT_EQ(small.size(), 2);
  std::mt19937_64 rng(3);
  std::vector<float> obs(S * 3), next(S * 3), actions(2), rewards(1), terminal(1);
  std::vector<std::int32_t> len(1), next_len(1);
  for (int k = 0; k < 20; ++k) {
    small.sample(1, rng, S, obs.data(), len.data(), actions.data(), rewards.data(), next.data(), next_len.data(),
                 terminal.data());
    EXPECT_GE(actions[0], 7.0f);
  }
}

TEST(SequenceReplayBuffer, LoadRejectsMissingCorruptAndMismatchedFiles) {
  SequenceReplayBuffer buf(4, 40, 3, 2);
  const std::vector<float> o(3, 1.0f);
  const double action[2] = {1, 2};
  buf.add(o.data(), 1, action, 1.0, o.data(), 1, false);
  const std::string path = testing::TempDir() + "armada_buffer_bad.bin";
  buf.save(path);
  SequenceReplayBuffer other(4, 40, 4, 2);
  EXPECT_THROW(other.load(path), std::invalid_argument);  // element size differs
  EXPECT_THROW(buf.load(path + ".missing"), std::invalid_argument);
  std::string bytes;
  {
    std::ifstream f(path, std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  }
  bytes[30] ^= 0x10;
  {
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    f << bytes;
  }
  try {
    buf.load(path);
    FAIL() << "a corrupt file loaded";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("corrupt"), std::string::npos);
  }
  EXPECT_EQ(buf.size(), 1);  // a failed load leaves the contents alone
}
