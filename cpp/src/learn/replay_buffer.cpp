#include "armada/learn/replay_buffer.hpp"

#include <algorithm>
#include <cstring>
#include <stdexcept>
#include <string>

namespace armada {

SequenceReplayBuffer::SequenceReplayBuffer(long capacity, long element_capacity, int element_size, int action_size)
    : capacity_(capacity), element_capacity_(element_capacity), element_size_(element_size), action_size_(action_size) {
  if (capacity < 1 || element_capacity < 2 || element_size < 1 || action_size < 1) {
    throw std::invalid_argument("replay buffer: expected positive capacities and sizes");
  }
  elements_.resize(static_cast<size_t>(element_capacity) * element_size);
  actions_.resize(static_cast<size_t>(capacity) * action_size);
  records_.resize(capacity);
}

void SequenceReplayBuffer::clear() { head_ = count_ = write_ = elements_used_ = 0; }

// Finds room for `need` contiguous elements at the write position (wrapping to the start when
// the end is too short), evicting the oldest transitions that overlap it or exceed the count.
long SequenceReplayBuffer::allocate(int need) {
  if (need > element_capacity_) {
    throw std::invalid_argument("replay buffer: a transition of " + std::to_string(need) +
                                " elements exceeds the element capacity " + std::to_string(element_capacity_));
  }
  auto evict_oldest = [&] {
    const Record& oldest = records_[head_];
    elements_used_ -= oldest.len + oldest.next_len;
    head_ = (head_ + 1) % capacity_;
    --count_;
  };
  if (write_ + need > element_capacity_) {
    // Records past the write position are the oldest (written before the last wrap): they go
    // first, then writing restarts at element 0.
    while (count_ > 0 && records_[head_].start >= write_) evict_oldest();
    write_ = 0;
  }
  const long begin = write_, end = write_ + need;
  // From here on the oldest records lie in memory order after the write position.
  while (count_ > 0) {
    const Record& oldest = records_[head_];
    const bool overlaps = oldest.start < end && begin < oldest.start + oldest.len + oldest.next_len;
    if (!overlaps && count_ < capacity_) break;
    evict_oldest();
  }
  write_ = end;
  return begin;
}

void SequenceReplayBuffer::add(const float* obs, int len, const double* action, double reward, const float* next_obs,
                               int next_len, bool terminal) {
  if (len < 1 || next_len < 1) throw std::invalid_argument("replay buffer: expected sequences of length >= 1");
  const long start = allocate(len + next_len);
  float* dst = elements_.data() + static_cast<size_t>(start) * element_size_;
  std::memcpy(dst, obs, sizeof(float) * len * element_size_);
  std::memcpy(dst + static_cast<size_t>(len) * element_size_, next_obs, sizeof(float) * next_len * element_size_);
  const long slot = (head_ + count_) % capacity_;
  Record& r = records_[slot];
  r.start = start;
  r.len = len;
  r.next_len = next_len;
  r.reward = static_cast<float>(reward);
  r.terminal = terminal;
  for (int k = 0; k < action_size_; ++k) actions_[slot * action_size_ + k] = static_cast<float>(action[k]);
  ++count_;
  elements_used_ += len + next_len;
}

int SequenceReplayBuffer::add_batch(const float* obs, const std::int32_t* lengths, int count, int seq_capacity,
                                    const double* actions, const double* rewards, const float* next_obs,
                                    const std::int32_t* next_lengths, const std::uint8_t* terminal) {
  int added = 0;
  const size_t row = static_cast<size_t>(seq_capacity) * element_size_;
  for (int a = 0; a < count; ++a) {
    if (lengths[a] < 1 || next_lengths[a] < 1) continue;
    add(obs + a * row, lengths[a], actions + static_cast<size_t>(a) * action_size_, rewards[a], next_obs + a * row,
        next_lengths[a], terminal[a] != 0);
    ++added;
  }
  return added;
}

int SequenceReplayBuffer::sample(int batch, std::mt19937_64& rng, int seq_capacity, float* obs, std::int32_t* lengths,
                                 float* actions, float* rewards, float* next_obs, std::int32_t* next_lengths,
                                 float* terminal) const {
  if (count_ == 0) throw std::logic_error("replay buffer: sampling from an empty buffer");
  const size_t row = static_cast<size_t>(seq_capacity) * element_size_;
  std::fill(obs, obs + batch * row, 0.0f);
  std::fill(next_obs, next_obs + batch * row, 0.0f);
  std::uniform_int_distribution<long> pick(0, count_ - 1);
  int longest = 0;
  for (int b = 0; b < batch; ++b) {
    const long k = pick(rng);
    const Record& r = at(k);
    if (r.len > seq_capacity || r.next_len > seq_capacity) {
      throw std::invalid_argument("replay buffer: seq_capacity " + std::to_string(seq_capacity) +
                                  " is shorter than a stored sequence");
    }
    const float* src = elements_.data() + static_cast<size_t>(r.start) * element_size_;
    std::memcpy(obs + b * row, src, sizeof(float) * r.len * element_size_);
    std::memcpy(next_obs + b * row, src + static_cast<size_t>(r.len) * element_size_,
                sizeof(float) * r.next_len * element_size_);
    lengths[b] = r.len;
    next_lengths[b] = r.next_len;
    rewards[b] = r.reward;
    terminal[b] = r.terminal ? 1.0f : 0.0f;
    const long slot = (head_ + k) % capacity_;
    std::memcpy(actions + static_cast<size_t>(b) * action_size_, actions_.data() + slot * action_size_,
                sizeof(float) * action_size_);
    longest = std::max({longest, r.len, r.next_len});
  }
  return longest;
}

int SequenceReplayBuffer::max_length() const {
  int longest = 0;
  for (long k = 0; k < count_; ++k) longest = std::max({longest, at(k).len, at(k).next_len});
  return longest;
}

}  // namespace armada
