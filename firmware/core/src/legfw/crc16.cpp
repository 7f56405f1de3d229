#include "legfw/crc16.hpp"

#include "legfw/spec.hpp"

namespace legfw {
namespace {

struct Table {
  uint16_t v[256];
  constexpr Table() : v() {
    for (unsigned i = 0; i < 256; ++i) {
      uint16_t c = static_cast<uint16_t>(i << 8);
      for (int b = 0; b < 8; ++b) {
        c = static_cast<uint16_t>((c & 0x8000) ? (c << 1) ^ spec::kCrcPoly : (c << 1));
      }
      v[i] = c;
    }
  }
};

constexpr Table kTable;

}  // namespace

uint16_t crc16_ccitt_false(const uint8_t* data, std::size_t n, uint16_t crc) {
  for (std::size_t i = 0; i < n; ++i) {
    crc = static_cast<uint16_t>((crc << 8) ^ kTable.v[((crc >> 8) ^ data[i]) & 0xFF]);
  }
  return static_cast<uint16_t>(crc ^ spec::kCrcXorOut);
}

}  // namespace legfw
