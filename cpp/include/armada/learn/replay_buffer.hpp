// A replay buffer of transitions whose observations are variable-length neighbour sequences,
// stored without padding (part of the core: no libtorch).
#pragma once

#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace armada {

/// One arm's transition: its observation sequence, action, reward, next observation sequence and
/// whether the episode ended there (terminated: no bootstrapping from the next observation).
/// Sequences live back to back in one element ring (107 floats per element), so a 1-element
/// sequence costs one element and a 10-element one ten: nothing is padded. The oldest
/// transitions are evicted when either the transition capacity or the element ring is full.
class SequenceReplayBuffer {
 public:
  /// A buffer of at most `capacity` transitions and `element_capacity` sequence elements
  /// (observation and next observation together), elements of `element_size` floats and actions
  /// of `action_size`. Throws std::invalid_argument for non-positive sizes.
  SequenceReplayBuffer(long capacity, long element_capacity, int element_size = 107, int action_size = 6);

  /// Adds one transition (obs: len x element_size, next_obs: next_len x element_size, both >= 1).
  void add(const float* obs, int len, const double* action, double reward, const float* next_obs, int next_len,
           bool terminal);

  /// Adds the transitions of every arm slot of a batched env step in one call: observations
  /// (count x seq_capacity x element_size) before the step with their lengths, actions (count x
  /// action_size), rewards (count), the observations after it, and terminal flags per slot. Slots
  /// whose length is 0 in either observation (no arm, or an env that was reset) are skipped.
  /// Returns the number added. Throws std::invalid_argument, adding nothing, when a length
  /// exceeds seq_capacity.
  int add_batch(const float* obs, const std::int32_t* lengths, int count, int seq_capacity, const double* actions,
                const double* rewards, const float* next_obs, const std::int32_t* next_lengths,
                const std::uint8_t* terminal);

  /// Samples `batch` transitions uniformly with replacement into padded outputs of seq_capacity
  /// elements per sequence (zeros past each length): obs and next_obs (batch x seq_capacity x
  /// element_size), lengths, actions (batch x action_size), rewards and terminal flags (batch).
  /// Returns the longest sequence in the batch (so a caller can trim the padding).
  int sample(int batch, std::mt19937_64& rng, int seq_capacity, float* obs, std::int32_t* lengths, float* actions,
             float* rewards, float* next_obs, std::int32_t* next_lengths, float* terminal) const;

  /// Transitions held.
  long size() const { return count_; }
  /// Transition capacity.
  long capacity() const { return capacity_; }
  /// Sequence elements held (observations and next observations).
  long elements() const { return elements_used_; }
  /// Longest sequence held.
  int max_length() const;
  /// Removes every transition.
  void clear();

  /// Writes every transition, oldest first, to `path` (format ARMADARB v1 with a CRC-32),
  /// atomically: an interrupted save leaves the previous file intact.
  void save(const std::string& path) const;
  /// Replaces the contents with those of a file written by save(), oldest first (so a smaller
  /// buffer keeps the newest). Throws std::invalid_argument for a missing, truncated, corrupt or
  /// mismatched file (element or action size).
  void load(const std::string& path);

 private:
  struct Record {
    long start = 0;  // first element of obs; next_obs follows it
    int len = 0, next_len = 0;
    float reward = 0;
    bool terminal = false;
  };
  long allocate(int need);
  const Record& at(long k) const { return records_[(head_ + k) % capacity_]; }

  long capacity_, element_capacity_;
  int element_size_, action_size_;
  std::vector<float> elements_, actions_;
  std::vector<Record> records_;
  long head_ = 0, count_ = 0, write_ = 0, elements_used_ = 0;
};

}  // namespace armada
