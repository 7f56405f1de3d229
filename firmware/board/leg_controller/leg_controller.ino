// Board layer for the M5Stack Core2 (ESP32, Arduino-ESP32): moves bytes between USB serial and the core, and
// CAN frames between the ESP32 TWAI controller and the core. Every decision is the core's (firmware/core);
// nothing here is tested on this machine, so it is kept short enough to check by eye.
#include <Arduino.h>
#include <M5Unified.h>
#include <driver/twai.h>
#include <esp_timer.h>
#include <string.h>

#include <legfw/controller.hpp>

#include "board_config.h"

namespace {

class UsbSerial : public legfw::ByteSink {
 public:
  void write(const uint8_t* data, size_t n) override { Serial.write(data, n); }
};

class Twai : public legfw::CanSink {
 public:
  bool send(const legfw::CanFrame& f) override {
    twai_message_t m = {};
    m.identifier = f.id;
    m.extd = f.extended ? 1 : 0;
    m.data_length_code = f.dlc;
    memcpy(m.data, f.data, sizeof m.data);
    return twai_transmit(&m, 0) == ESP_OK;  // queue only: the loop never waits for the bus
  }
};

UsbSerial usb;
Twai can_bus;
legfw::LegController* controller = nullptr;

}  // namespace

void setup() {
  auto cfg = M5.config();
  cfg.output_power = true;   // 5 V on the Grove ports for the CAN transceiver unit
  cfg.serial_baudrate = 0;   // Serial is opened below, with a larger receive buffer
  M5.begin(cfg);
  Serial.setRxBufferSize(4096);
  Serial.begin(LEGFW_BAUD);
  M5.Display.setTextSize(3);
  M5.Display.printf("modgait leg %d\n", LEGFW_LEG_ID);

  twai_general_config_t g = TWAI_GENERAL_CONFIG_DEFAULT((gpio_num_t)LEGFW_CAN_TX_PIN, (gpio_num_t)LEGFW_CAN_RX_PIN,
                                                        TWAI_MODE_NORMAL);
  g.tx_queue_len = 64;
  g.rx_queue_len = 64;
  const twai_timing_config_t t = TWAI_TIMING_CONFIG_1MBITS();
  const twai_filter_config_t f = TWAI_FILTER_CONFIG_ACCEPT_ALL();
  if (twai_driver_install(&g, &t, &f) != ESP_OK || twai_start() != ESP_OK) M5.Display.println("CAN init failed");

  static legfw::LegController ctl(board_config(), usb, can_bus);
  controller = &ctl;
}

void loop() {
  uint8_t buf[256];
  int avail;
  while ((avail = Serial.available()) > 0) {
    const size_t n = Serial.read(buf, avail < (int)sizeof buf ? (size_t)avail : sizeof buf);
    controller->on_serial(buf, n, (uint64_t)esp_timer_get_time());
  }
  twai_message_t m;
  while (twai_receive(&m, 0) == ESP_OK) {
    legfw::CanFrame f;
    f.id = m.identifier;
    f.extended = m.extd;
    f.dlc = m.data_length_code;
    memcpy(f.data, m.data, sizeof f.data);
    controller->on_can(f, (uint64_t)esp_timer_get_time());
  }
  twai_status_info_t s;
  if (twai_get_status_info(&s) == ESP_OK) {  // bus-off after wiring trouble: recover and restart
    if (s.state == TWAI_STATE_BUS_OFF) twai_initiate_recovery();
    if (s.state == TWAI_STATE_STOPPED) twai_start();
  }
  controller->tick((uint64_t)esp_timer_get_time());
}
