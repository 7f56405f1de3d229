// The leg's CyberGear motors on one CAN bus: start sequence, motion commands, safe stop, feedback tracking.
#pragma once

#include <cstdint>

#include "legfw/cybergear.hpp"
#include "legfw/io.hpp"
#include "legfw/spec.hpp"

namespace legfw {

struct MotorStart {
  uint32_t can_timeout_raw = 0;  // written to can_timeout: the motor stops by itself when the board goes silent
  float torque_limit_nm = 12;    // written to limit_torque
};

class MotorGroup {
 public:
  enum class Phase : uint8_t { kOff, kStarting, kEnabled, kStopping };
  enum class StartResult : uint8_t { kPending, kDone, kFailed };

  MotorGroup(CanSink& can, const uint8_t* ids, uint8_t n, uint8_t host_id, uint32_t reply_timeout_us);

  // Start sequence, one step at a time, each step waiting for every motor's feedback (like the Python
  // CyberGearBus.start): stop + clear faults, run_mode = operation control, can_timeout, limit_torque, enable.
  void begin_start(const MotorStart& cfg, uint64_t now_us);
  StartResult poll_start(uint64_t now_us);
  uint8_t failed_motor() const { return failed_motor_; }  // the first motor that did not answer

  // One type-1 command per motor (q, v in motor order). False if a value was NaN (nothing sent).
  bool command(const double* q, const double* v, double kp, double kd);
  // limit_torque to every motor without waiting (a new session on motors that are already enabled).
  void write_torque_limit(float torque_nm);
  // Safe mode: type-4 stop to every motor now; repeated every 10 ms to motors whose feedback does not yet
  // show reset mode (at most 10 times); returns the number of motors sent a stop.
  uint8_t safe_stop(uint64_t now_us);
  void tick(uint64_t now_us);

  // Feed every received CAN frame; returns true if it was feedback from one of our motors.
  bool on_can(const CanFrame& f, uint64_t now_us);

  Phase phase() const { return phase_; }
  bool enabled() const { return phase_ == Phase::kEnabled; }
  uint8_t count() const { return n_; }
  uint8_t id(uint8_t i) const { return ids_[i]; }
  bool has_feedback(uint8_t i) const { return fb_time_us_[i] != 0; }
  const cybergear::Feedback& feedback(uint8_t i) const { return fb_[i]; }
  uint64_t feedback_time_us(uint8_t i) const { return fb_time_us_[i]; }
  uint32_t clamps() const { return clamps_; }
  uint32_t frames_sent() const { return sent_; }
  uint32_t send_failures() const { return send_failures_; }

 private:
  enum class StartStep : uint8_t { kStopClear, kRunMode, kCanTimeout, kLimitTorque, kEnable, kDone };
  void send_step(uint64_t now_us);
  void send(const CanFrame& f);

  CanSink& can_;
  uint8_t ids_[spec::kMaxJoints] = {};
  uint8_t n_ = 0;
  uint8_t host_id_ = 0;
  uint32_t reply_timeout_us_ = 50000;
  Phase phase_ = Phase::kOff;
  StartStep step_ = StartStep::kStopClear;
  MotorStart start_cfg_;
  uint64_t step_sent_us_ = 0;
  bool replied_[spec::kMaxJoints] = {};
  uint8_t failed_motor_ = 0;
  cybergear::Feedback fb_[spec::kMaxJoints];
  uint64_t fb_time_us_[spec::kMaxJoints] = {};
  uint64_t stop_sent_us_ = 0;
  uint8_t stop_repeats_ = 0;
  uint32_t clamps_ = 0, sent_ = 0, send_failures_ = 0;
};

}  // namespace legfw
