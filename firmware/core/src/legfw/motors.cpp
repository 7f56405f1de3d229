#include "legfw/motors.hpp"

namespace legfw {

namespace {
constexpr uint64_t kStopRepeatUs = 10000;
constexpr uint8_t kStopRepeats = 10;
}  // namespace

MotorGroup::MotorGroup(CanSink& can, const uint8_t* ids, uint8_t n, uint8_t host_id, uint32_t reply_timeout_us)
    : can_(can), n_(n > spec::kMaxJoints ? spec::kMaxJoints : n), host_id_(host_id), reply_timeout_us_(reply_timeout_us) {
  for (uint8_t i = 0; i < n_; ++i) ids_[i] = ids[i];
}

void MotorGroup::send(const CanFrame& f) {
  ++sent_;
  if (!can_.send(f)) ++send_failures_;
}

void MotorGroup::begin_start(const MotorStart& cfg, uint64_t now_us) {
  start_cfg_ = cfg;
  phase_ = Phase::kStarting;
  step_ = StartStep::kStopClear;
  send_step(now_us);
}

void MotorGroup::send_step(uint64_t now_us) {
  step_sent_us_ = now_us;
  for (uint8_t i = 0; i < n_; ++i) {
    replied_[i] = false;
    CanFrame f;
    switch (step_) {
      case StartStep::kStopClear:
        cybergear::encode_stop(ids_[i], host_id_, true, f);
        break;
      case StartStep::kRunMode:
        cybergear::encode_write_param(ids_[i], host_id_, cgspec::kParamRunMode,
                                      static_cast<double>(cgspec::RunMode::kOperation), f);
        break;
      case StartStep::kCanTimeout:
        cybergear::encode_write_param(ids_[i], host_id_, cgspec::kParamCanTimeout, start_cfg_.can_timeout_raw, f);
        break;
      case StartStep::kLimitTorque:
        cybergear::encode_write_param(ids_[i], host_id_, cgspec::kParamLimitTorque, start_cfg_.torque_limit_nm, f);
        break;
      case StartStep::kEnable:
        cybergear::encode_enable(ids_[i], host_id_, f);
        break;
      case StartStep::kDone:
        return;
    }
    send(f);
  }
}

MotorGroup::StartResult MotorGroup::poll_start(uint64_t now_us) {
  if (phase_ == Phase::kEnabled) return StartResult::kDone;
  if (phase_ != Phase::kStarting) return StartResult::kFailed;
  bool all = true;
  for (uint8_t i = 0; i < n_; ++i) all = all && replied_[i];
  if (all) {
    step_ = static_cast<StartStep>(static_cast<uint8_t>(step_) + 1);
    if (step_ == StartStep::kDone) {
      phase_ = Phase::kEnabled;
      return StartResult::kDone;
    }
    send_step(now_us);
    return StartResult::kPending;
  }
  if (now_us - step_sent_us_ > reply_timeout_us_) {
    for (uint8_t i = 0; i < n_; ++i) {
      if (!replied_[i]) {
        failed_motor_ = ids_[i];
        break;
      }
    }
    safe_stop(now_us);
    return StartResult::kFailed;
  }
  return StartResult::kPending;
}

bool MotorGroup::command(const double* q, const double* v, double kp, double kd) {
  if (phase_ != Phase::kEnabled) return false;
  CanFrame frames[spec::kMaxJoints];
  for (uint8_t i = 0; i < n_; ++i) {
    cybergear::MotionCommand c;
    c.motor_id = ids_[i];
    c.angle_rad = q[i];
    c.velocity_rad_s = v[i];
    c.kp = kp;
    c.kd = kd;
    if (!cybergear::encode_motion(c, frames[i], &clamps_)) return false;
  }
  for (uint8_t i = 0; i < n_; ++i) send(frames[i]);
  return true;
}

void MotorGroup::write_torque_limit(float torque_nm) {
  for (uint8_t i = 0; i < n_; ++i) {
    CanFrame f;
    cybergear::encode_write_param(ids_[i], host_id_, cgspec::kParamLimitTorque, torque_nm, f);
    send(f);
  }
}

uint8_t MotorGroup::safe_stop(uint64_t now_us) {
  for (uint8_t i = 0; i < n_; ++i) {
    CanFrame f;
    cybergear::encode_stop(ids_[i], host_id_, false, f);
    send(f);
  }
  phase_ = Phase::kStopping;
  stop_sent_us_ = now_us;
  stop_repeats_ = 0;
  return n_;
}

void MotorGroup::tick(uint64_t now_us) {
  if (phase_ != Phase::kStopping || stop_repeats_ >= kStopRepeats || now_us - stop_sent_us_ < kStopRepeatUs) return;
  bool resent = false;
  for (uint8_t i = 0; i < n_; ++i) {
    const bool confirmed = fb_time_us_[i] > stop_sent_us_ && fb_[i].mode == static_cast<uint8_t>(cgspec::MotorMode::kReset);
    if (!confirmed) {
      CanFrame f;
      cybergear::encode_stop(ids_[i], host_id_, false, f);
      send(f);
      resent = true;
    }
  }
  stop_sent_us_ = now_us;
  stop_repeats_ = resent ? static_cast<uint8_t>(stop_repeats_ + 1) : kStopRepeats;
}

bool MotorGroup::on_can(const CanFrame& f, uint64_t now_us) {
  cybergear::Feedback fb;
  if (!cybergear::decode_feedback(f, fb) || fb.host_id != host_id_) return false;
  for (uint8_t i = 0; i < n_; ++i) {
    if (ids_[i] == fb.motor_id) {
      fb_[i] = fb;
      fb_time_us_[i] = now_us ? now_us : 1;
      if (now_us >= step_sent_us_) replied_[i] = true;
      return true;
    }
  }
  return false;
}

}  // namespace legfw
