#include <gtest/gtest.h>

#include <cmath>

#include "legfw/cybergear.hpp"

using namespace legfw;
using namespace legfw::cybergear;

TEST(CyberGear, U16MappingEndsAndClamps) {
  uint16_t u = 0;
  uint32_t clamps = 0;
  ASSERT_TRUE(float_to_u16(cgspec::kAngleRadMin, cgspec::kAngleRadMin, cgspec::kAngleRadMax, u, &clamps));
  EXPECT_EQ(u, 0);
  ASSERT_TRUE(float_to_u16(cgspec::kAngleRadMax, cgspec::kAngleRadMin, cgspec::kAngleRadMax, u, &clamps));
  EXPECT_EQ(u, 65535);
  EXPECT_EQ(clamps, 0u);
  ASSERT_TRUE(float_to_u16(100.0, cgspec::kAngleRadMin, cgspec::kAngleRadMax, u, &clamps));
  EXPECT_EQ(u, 65535);
  ASSERT_TRUE(float_to_u16(-1e9, cgspec::kTorqueNmMin, cgspec::kTorqueNmMax, u, &clamps));
  EXPECT_EQ(u, 0);
  EXPECT_EQ(clamps, 2u);
  EXPECT_FALSE(float_to_u16(std::nan(""), 0, 1, u));
  EXPECT_EQ(u16_to_float(0, -30, 30), -30.0);
  EXPECT_EQ(u16_to_float(65535, -30, 30), 30.0);
}

TEST(CyberGear, MotionLayout) {
  MotionCommand c;
  c.motor_id = 7;
  c.angle_rad = cgspec::kAngleRadMax;
  c.velocity_rad_s = cgspec::kVelocityRadSMax;
  c.kp = cgspec::kKpMax;
  c.kd = cgspec::kKdMax;
  c.torque_nm = cgspec::kTorqueNmMax;
  CanFrame f;
  ASSERT_TRUE(encode_motion(c, f));
  EXPECT_TRUE(f.extended);
  EXPECT_EQ(f.id, (1u << 24) | (0xFFFFu << 8) | 7u);
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], 0xFF);
  MotionCommand back;
  ASSERT_TRUE(decode_motion(f, back));
  EXPECT_EQ(back.angle_rad, c.angle_rad);
  EXPECT_EQ(back.motor_id, 7);
  c.angle_rad = 1.2345;
  ASSERT_TRUE(encode_motion(c, f));
  ASSERT_TRUE(decode_motion(f, back));
  EXPECT_LE(std::fabs(back.angle_rad - 1.2345), (cgspec::kAngleRadMax - cgspec::kAngleRadMin) / 65535 / 2 + 1e-12);
}

TEST(CyberGear, FeedbackRoundTripWithFaultsAndMode) {
  Feedback fb;
  fb.motor_id = 5;
  fb.host_id = 0xFD;
  fb.angle_rad = cgspec::kAngleRadMin;
  fb.velocity_rad_s = cgspec::kVelocityRadSMax;
  fb.torque_nm = cgspec::kTorqueNmMin;
  fb.temperature_c = 41.3;
  fb.faults = 0x25;
  fb.mode = static_cast<uint8_t>(cgspec::MotorMode::kMotor);
  CanFrame f;
  ASSERT_TRUE(encode_feedback(fb, f));
  EXPECT_EQ(id_comm_type(f.id), 2);
  EXPECT_EQ(id_target(f.id), 0xFD);
  Feedback back;
  ASSERT_TRUE(decode_feedback(f, back));
  EXPECT_EQ(back.motor_id, 5);
  EXPECT_EQ(back.faults, 0x25);
  EXPECT_EQ(back.mode, 2);
  EXPECT_DOUBLE_EQ(back.temperature_c, 41.3);
  EXPECT_EQ(back.angle_rad, cgspec::kAngleRadMin);
  CanFrame motion;
  MotionCommand c;
  ASSERT_TRUE(encode_motion(c, motion));
  EXPECT_FALSE(decode_feedback(motion, back));  // wrong communication type
}

TEST(CyberGear, ParamWritesAndTimeout) {
  CanFrame f;
  encode_write_param(9, 0, cgspec::kParamRunMode, 0, f);
  EXPECT_EQ(f.id, (18u << 24) | 9u);
  const uint8_t run_mode[8] = {0x05, 0x70, 0, 0, 0, 0, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(f.data[i], run_mode[i]);
  encode_write_param(9, 0, cgspec::kParamCanTimeout, 5, f);
  EXPECT_EQ(f.data[0], 0x28);
  EXPECT_EQ(f.data[1], 0x70);
  EXPECT_EQ(f.data[4], 5);
  ParamWrite p;
  ASSERT_TRUE(decode_write_param(f, p));
  EXPECT_EQ(p.index, 0x7028);
  EXPECT_EQ(p.value, 5.0);
  encode_write_param(9, 0, cgspec::kParamLimitTorque, 7.5, f);
  ASSERT_TRUE(decode_write_param(f, p));
  EXPECT_EQ(p.value, 7.5);
  EXPECT_EQ(can_timeout_raw(0.1), 5u);
  EXPECT_EQ(can_timeout_raw(0), 0u);
  EXPECT_EQ(can_timeout_raw(0.001), 1u);
  EXPECT_EQ(can_timeout_raw(1e9), cgspec::kCanTimeoutMaxRaw);
  encode_stop(4, 0xAA, true, f);
  EXPECT_EQ(f.id, (4u << 24) | (0xAAu << 8) | 4u);
  EXPECT_EQ(f.data[0], 1);
}
