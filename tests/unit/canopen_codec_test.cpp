#include <gtest/gtest.h>

#include <limits>

#include "usard/drivers/canopen/codec.hpp"

namespace usard::drivers::canopen {
namespace {

template <typename T>
T decodeAs(const hal::CanFrame& f) {
  const auto r = decode(f);
  const auto* msg = std::get_if<Message>(&r);
  EXPECT_NE(msg, nullptr) << "decode failed";
  const T* m = msg != nullptr ? std::get_if<T>(msg) : nullptr;
  EXPECT_NE(m, nullptr) << "wrong message type";
  return m != nullptr ? *m : T{};
}

DecodeError errorOf(const hal::CanFrame& f) {
  const auto r = decode(f);
  EXPECT_TRUE(std::holds_alternative<DecodeError>(r));
  return std::holds_alternative<DecodeError>(r) ? std::get<DecodeError>(r) : DecodeError::kUnsupported;
}

TEST(CanopenCodec, Tpdo1LayoutIsLittleEndianPositionThenVelocity) {
  const hal::CanFrame f = encode(PositionVelocity{5, 0x12345678, -2});
  EXPECT_EQ(f.id, 0x185U);
  EXPECT_EQ(f.dlc, 8);
  EXPECT_EQ(f.data[0], 0x78);
  EXPECT_EQ(f.data[3], 0x12);
  EXPECT_EQ(f.data[4], 0xFE);
  EXPECT_EQ(f.data[7], 0xFF);
  const auto back = decodeAs<PositionVelocity>(f);
  EXPECT_EQ(back.node, 5);
  EXPECT_EQ(back.position, 0x12345678);
  EXPECT_EQ(back.velocity, -2);
}

TEST(CanopenCodec, ExtremesRoundTrip) {
  for (const std::int32_t v :
       {std::numeric_limits<std::int32_t>::min(), -1, 0, 1, std::numeric_limits<std::int32_t>::max()}) {
    const auto back = decodeAs<PositionVelocity>(encode(PositionVelocity{127, v, v}));
    EXPECT_EQ(back.position, v);
    EXPECT_EQ(back.velocity, v);
  }
}

TEST(CanopenCodec, HeartbeatEmergencyAndSync) {
  const auto hb = decodeAs<Heartbeat>(encode(Heartbeat{3, NmtState::kOperational}));
  EXPECT_EQ(hb.node, 3);
  EXPECT_EQ(hb.state, NmtState::kOperational);
  Emergency e;
  e.node = 2;
  e.error_code = 0x8140;  // recovered from bus off
  e.error_register = 0x11;
  e.vendor = {1, 2, 3, 4, 5};
  const auto back = decodeAs<Emergency>(encode(e));
  EXPECT_EQ(back.error_code, 0x8140);
  EXPECT_EQ(back.error_register, 0x11);
  EXPECT_EQ(back.vendor[4], 5);
  EXPECT_EQ(encode(e).id, 0x082U);
  (void)decodeAs<Sync>(encodeSync());
}

TEST(CanopenCodec, RejectsMalformedFrames) {
  hal::CanFrame short_pdo = encode(PositionVelocity{1, 0, 0});
  short_pdo.dlc = 6;
  EXPECT_EQ(errorOf(short_pdo), DecodeError::kBadLength);
  hal::CanFrame too_long = short_pdo;
  too_long.dlc = 15;  // a corrupt DLC must not make us read past the data
  EXPECT_EQ(errorOf(too_long), DecodeError::kBadLength);
  hal::CanFrame node0 = encode(PositionVelocity{1, 0, 0});
  node0.id = 0x180;
  EXPECT_EQ(errorOf(node0), DecodeError::kBadNode);
  hal::CanFrame state = encode(Heartbeat{1, NmtState::kOperational});
  state.data[0] = 0x33;
  EXPECT_EQ(errorOf(state), DecodeError::kBadState);
  hal::CanFrame sdo;
  sdo.id = 0x581;
  sdo.dlc = 8;
  EXPECT_EQ(errorOf(sdo), DecodeError::kUnsupported);
  EXPECT_FALSE(toString(DecodeError::kBadLength).empty());
}

TEST(PositionUnwrapper, ContinuesAcrossTheWrap) {
  PositionUnwrapper u;
  const std::int32_t near_max = std::numeric_limits<std::int32_t>::max() - 10;
  const std::int64_t start = u.update(near_max);
  EXPECT_EQ(start, near_max);
  const std::int32_t wrapped = static_cast<std::int32_t>(static_cast<std::uint32_t>(near_max) + 25U);
  EXPECT_EQ(u.update(wrapped), start + 25);
  EXPECT_EQ(u.update(static_cast<std::int32_t>(static_cast<std::uint32_t>(wrapped) - 100U)), start - 75);
}

}  // namespace
}  // namespace usard::drivers::canopen
