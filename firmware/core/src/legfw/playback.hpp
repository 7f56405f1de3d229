// Trajectory buffer and playback: samples arrive at the START sample period, motors are commanded at the
// command period; each command is the linear interpolation of the two samples around the playback time.
//
// Playback time advances one command period per step() only when the samples it needs have arrived; when
// they have not (the PC is late) it waits on the current point instead of skipping ahead, so every sample
// is played, in order, with no jump. Linear interpolation never leaves the interval between two samples, so
// it cannot cross a position limit that both respect.
#pragma once

#include <cstddef>
#include <cstdint>

#include "legfw/spec.hpp"

namespace legfw {

class Playback {
 public:
  static constexpr std::size_t kCapacity = 128;  // samples (2.56 s at 50 Hz)

  enum class Step : uint8_t {
    kNone,      // nothing to play yet (no sample, or still filling the lead): keep the previous command
    kPlay,      // q holds the command for the next playback point
    kUnderrun,  // the next sample has not arrived: q repeats the current point
    kHold,      // the stream ended (STOP) and everything was played: q is the last sample
  };

  // A new session: n joints, sample period P, command period C, start once `lead_samples` periods are buffered.
  void begin(uint8_t n_joints, uint32_t sample_period_us, uint32_t cmd_period_us, uint8_t lead_samples);
  void clear();  // no session: step() returns kNone
  bool full() const { return size_ == kCapacity; }
  bool push(const int16_t* raw);  // false when full
  void end_of_stream() { eos_ = true; }
  Step step(double* q);

  bool active() const { return n_ != 0; }
  bool started() const { return started_; }
  bool finished() const { return finished_; }
  uint32_t received() const { return received_; }
  uint64_t time_us() const { return tau_us_; }
  uint32_t underrun_steps() const { return underruns_; }

 private:
  const int16_t* sample(uint32_t index) const;  // index must be buffered
  void interpolate(uint64_t tau, double* q) const;
  void drop_before(uint32_t index);

  int16_t buf_[kCapacity][spec::kMaxJoints] = {};
  std::size_t head_ = 0, size_ = 0;
  uint32_t base_ = 0;      // sample index of buf_[head_]
  uint32_t received_ = 0;  // samples pushed this session
  uint8_t n_ = 0;
  uint32_t period_us_ = 0, cmd_us_ = 0;
  uint8_t lead_ = 0;
  uint64_t tau_us_ = 0;
  bool started_ = false, eos_ = false, finished_ = false;
  uint32_t underruns_ = 0;
};

}  // namespace legfw
