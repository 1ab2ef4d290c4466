// Fuzz target: CAN frames into the CANopen decoders (id, dlc, data, repeated):
// PDO/heartbeat/EMCY/SYNC, SDO responses (the driver's side) and SDO
// requests (the emulator's side), with the names of what they carry.
#include <cstdint>
#include <cstring>

#include "usard/drivers/canopen/codec.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  usard::drivers::canopen::PositionUnwrapper unwrap;
  for (std::size_t at = 0; at + 11 <= size; at += 11) {
    usard::hal::CanFrame frame;
    frame.id = static_cast<std::uint32_t>(data[at] | (data[at + 1] << 8U));
    frame.dlc = data[at + 2];
    std::memcpy(frame.data.data(), data + at + 3, 8);
    if (const auto r = usard::drivers::canopen::decodeSdoResponse(frame))
      (void)usard::drivers::canopen::describeSdoAbort(r->abort_code);
    (void)usard::drivers::canopen::decodeSdoRequest(frame);
    const auto decoded = usard::drivers::canopen::decode(frame);
    if (const auto* msg = std::get_if<usard::drivers::canopen::Message>(&decoded)) {
      if (const auto* pv = std::get_if<usard::drivers::canopen::PositionVelocity>(msg))
        (void)unwrap.update(pv->position);
      if (const auto* em = std::get_if<usard::drivers::canopen::Emergency>(msg))
        (void)usard::drivers::canopen::describeEmergency(em->error_code);
    }
  }
  return 0;
}
