#include "armada/learn/replay_buffer.hpp"

#include "armada/learn/binary_file.hpp"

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
  // Lengths past the sequence capacity would read past a slot's row: refuse the batch before
  // adding any of it.
  for (int a = 0; a < count; ++a) {
    if (lengths[a] > seq_capacity || next_lengths[a] > seq_capacity) {
      throw std::invalid_argument("replay buffer: expected sequence lengths <= " + std::to_string(seq_capacity) +
                                  ", got " + std::to_string(std::max(lengths[a], next_lengths[a])) + " in slot " +
                                  std::to_string(a));
    }
  }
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

namespace armada {

namespace {
constexpr char kBufferMagic[8] = {'A', 'R', 'M', 'A', 'D', 'A', 'R', 'B'};
constexpr std::uint32_t kBufferVersion = 1;
}  // namespace

void SequenceReplayBuffer::save(const std::string& path) const {
  std::vector<unsigned char> bytes;
  size_t total = 0;
  for (long k = 0; k < count_; ++k) total += static_cast<size_t>(at(k).len + at(k).next_len) * element_size_;
  bytes.reserve(32 + static_cast<size_t>(count_) * (16 + 4 * action_size_) + 4 * total);
  auto put = [&](const void* p, size_t n) {
    const auto* c = static_cast<const unsigned char*>(p);
    bytes.insert(bytes.end(), c, c + n);
  };
  put(kBufferMagic, 8);
  const std::uint32_t header[3] = {kBufferVersion, static_cast<std::uint32_t>(element_size_),
                                   static_cast<std::uint32_t>(action_size_)};
  put(header, sizeof(header));
  const std::int64_t count = count_;
  put(&count, 8);
  for (long k = 0; k < count_; ++k) {
    const Record& r = at(k);
    const std::int32_t lens[2] = {r.len, r.next_len};
    put(lens, sizeof(lens));
    put(&r.reward, 4);
    const std::uint8_t terminal = r.terminal;
    put(&terminal, 1);
    put(actions_.data() + ((head_ + k) % capacity_) * action_size_, sizeof(float) * action_size_);
    put(elements_.data() + static_cast<size_t>(r.start) * element_size_,
        sizeof(float) * static_cast<size_t>(r.len + r.next_len) * element_size_);
  }
  const std::uint32_t crc = crc32(bytes.data(), bytes.size());
  put(&crc, 4);
  write_file_atomically(path, bytes);
}

void SequenceReplayBuffer::load(const std::string& path) {
  auto fail = [&](const std::string& what) -> void { throw std::invalid_argument("replay buffer: " + path + " " + what); };
  std::vector<unsigned char> bytes;
  try {
    bytes = read_file(path);
  } catch (const std::runtime_error&) {
    fail("cannot be opened");
  }
  if (bytes.size() < 8 + 12 + 8 + 4) fail("is truncated");
  if (std::memcmp(bytes.data(), kBufferMagic, 8) != 0) fail("is not an armada replay buffer");
  std::uint32_t stored;
  std::memcpy(&stored, bytes.data() + bytes.size() - 4, 4);
  if (crc32(bytes.data(), bytes.size() - 4) != stored) fail("is corrupt (CRC mismatch)");
  size_t pos = 8;
  const size_t end = bytes.size() - 4;
  auto take = [&](void* out, size_t n) {
    if (pos + n > end) fail("is truncated");
    std::memcpy(out, bytes.data() + pos, n);
    pos += n;
  };
  std::uint32_t header[3];
  take(header, sizeof(header));
  if (header[0] != kBufferVersion) fail("has unsupported version " + std::to_string(header[0]));
  if (static_cast<int>(header[1]) != element_size_ || static_cast<int>(header[2]) != action_size_) {
    fail("holds elements of " + std::to_string(header[1]) + " and actions of " + std::to_string(header[2]) +
         " floats, this buffer " + std::to_string(element_size_) + " and " + std::to_string(action_size_));
  }
  std::int64_t count;
  take(&count, 8);
  if (count < 0) fail("has a negative count");
  clear();
  std::vector<float> action(action_size_), seq;
  std::vector<double> action_d(action_size_);
  for (std::int64_t k = 0; k < count; ++k) {
    std::int32_t lens[2];
    take(lens, sizeof(lens));
    if (lens[0] < 1 || lens[1] < 1 || lens[0] + lens[1] > element_capacity_) fail("has an implausible sequence length");
    float reward;
    std::uint8_t terminal;
    take(&reward, 4);
    take(&terminal, 1);
    take(action.data(), sizeof(float) * action_size_);
    seq.resize(static_cast<size_t>(lens[0] + lens[1]) * element_size_);
    take(seq.data(), sizeof(float) * seq.size());
    for (int j = 0; j < action_size_; ++j) action_d[j] = action[j];
    add(seq.data(), lens[0], action_d.data(), reward, seq.data() + static_cast<size_t>(lens[0]) * element_size_,
        lens[1], terminal != 0);
  }
  if (pos != end) fail("has trailing bytes");
}

}  // namespace armada
