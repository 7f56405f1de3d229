// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor), the link's frame check.
#pragma once

#include <cstddef>
#include <cstdint>

namespace legfw {

uint16_t crc16_ccitt_false(const uint8_t* data, std::size_t n, uint16_t crc = 0xFFFF);

}  // namespace legfw
