#include "legfw/playback.hpp"

#include <cstring>

namespace legfw {

void Playback::begin(uint8_t n_joints, uint32_t sample_period_us, uint32_t cmd_period_us, uint8_t lead_samples) {
  clear();
  n_ = n_joints;
  period_us_ = sample_period_us;
  cmd_us_ = cmd_period_us;
  lead_ = lead_samples;
}

void Playback::clear() {
  head_ = size_ = 0;
  base_ = received_ = 0;
  n_ = 0;
  tau_us_ = 0;
  started_ = eos_ = finished_ = false;
  underruns_ = 0;
}

bool Playback::push(const int16_t* raw) {
  if (!n_ || full()) return false;
  std::memcpy(buf_[(head_ + size_) % kCapacity], raw, n_ * sizeof(int16_t));
  ++size_;
  ++received_;
  return true;
}

const int16_t* Playback::sample(uint32_t index) const { return buf_[(head_ + (index - base_)) % kCapacity]; }

void Playback::drop_before(uint32_t index) {
  while (size_ && base_ < index) {
    head_ = (head_ + 1) % kCapacity;
    --size_;
    ++base_;
  }
}

void Playback::interpolate(uint64_t tau, double* q) const {
  const uint32_t k = static_cast<uint32_t>(tau / period_us_);
  const uint64_t rem = tau - static_cast<uint64_t>(k) * period_us_;
  const int16_t* a = sample(k);
  if (rem == 0) {
    for (uint8_t j = 0; j < n_; ++j) q[j] = a[j] * spec::kAngleScaleRad;
    return;
  }
  const int16_t* b = sample(k + 1);
  const double frac = static_cast<double>(rem) / static_cast<double>(period_us_);
  for (uint8_t j = 0; j < n_; ++j) {
    const double qa = a[j] * spec::kAngleScaleRad;
    const double qb = b[j] * spec::kAngleScaleRad;
    q[j] = qa + (qb - qa) * frac;
  }
}

Playback::Step Playback::step(double* q) {
  if (!n_ || received_ == 0) return Step::kNone;
  if (finished_) {
    interpolate(static_cast<uint64_t>(received_ - 1) * period_us_, q);
    return Step::kHold;
  }
  if (!started_) {
    if (received_ <= lead_ && !eos_) return Step::kNone;
    started_ = true;
    tau_us_ = 0;
    interpolate(0, q);
    return Step::kPlay;
  }
  const uint64_t next = tau_us_ + cmd_us_;
  const uint32_t k = static_cast<uint32_t>(next / period_us_);
  const bool between = next - static_cast<uint64_t>(k) * period_us_ != 0;
  if (static_cast<uint64_t>(k) + (between ? 1 : 0) < received_) {
    tau_us_ = next;
    drop_before(k);
    interpolate(tau_us_, q);
    return Step::kPlay;
  }
  if (eos_) {  // the last sample is never skipped: end exactly on it
    finished_ = true;
    drop_before(received_ - 1);
    tau_us_ = static_cast<uint64_t>(received_ - 1) * period_us_;
    interpolate(tau_us_, q);
    return Step::kHold;
  }
  ++underruns_;
  interpolate(tau_us_, q);
  return Step::kUnderrun;
}

}  // namespace legfw
