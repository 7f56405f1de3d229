// What differs from board to board: the leg id, pins, motor CAN ids and the compiled-in ranges.
// Set LEGFW_LEG_ID per board (PlatformIO: the env leg1..leg6; Arduino CLI: --build-property, see README).
#pragma once

#include <legfw/controller.hpp>

#ifndef LEGFW_LEG_ID
#define LEGFW_LEG_ID 1  // the trajectory's leg number (joint_leg), 1..254
#endif

#define LEGFW_BAUD 921600     // USB serial (the Core2's USB-UART bridge), as modgait deploy's default
#define LEGFW_CAN_TX_PIN 14   // Port C (blue): GPIO 14 -> transceiver TXD
#define LEGFW_CAN_RX_PIN 13   // Port C (blue): GPIO 13 <- transceiver RXD

inline legfw::ControllerConfig board_config() {
  legfw::ControllerConfig c;
  c.leg_id = LEGFW_LEG_ID;
  c.n_motors = 3;  // joint i of the leg (trajectory column order) drives CAN id motor_ids[i]
  c.motor_ids[0] = 1;
  c.motor_ids[1] = 2;
  c.motor_ids[2] = 3;
  c.host_can_id = 0x00;
  // Mechanical ranges of the modgait hexapod leg (yaw +-60 deg, hip and knee +-165 deg): START limits beyond
  // them are clamped to them and reported. Use the motor's +-4 pi if the leg has no hard stops.
  const double lo[3] = {-1.0471975511965976, -2.8797932657906435, -2.8797932657906435};
  for (int j = 0; j < 3; ++j) {
    c.joint_min_rad[j] = lo[j];
    c.joint_max_rad[j] = -lo[j];
  }
  c.kp_max = 500.0;  // the CyberGear's ranges; lower them to cap what any START can ask for
  c.kd_max = 5.0;
  c.velocity_max_rad_s = 30.0;
  c.torque_max_nm = 12.0;
  c.cmd_period_us = 2000;  // 500 Hz motor commands: 3 motors x 2 frames x 500 Hz = 40 % of 1 Mbit/s
  c.watchdog_ms = 250;     // > the PC's 6 x 30 ms retry budget, so a retrying PC is not cut off
  c.can_timeout_ms = 100;  // the motors stop by themselves if this board goes silent
  return c;
}
