// The binary TCP protocol's frames (SPEC section 5, docs/protocol.md):
// little-endian, fixed size, pipelined, answered in request order.
//
//   request, 64 bytes:  u32 magic 0x51504D46 ("FMPQ"), u32 id, f64 x[6], f64 psi
//   response, 72 bytes: u32 magic 0x52504D46 ("FMPR"), u32 id, i32 status,
//                       i32 region, f64 v[3], f64 thrust, f64 roll, f64 pitch,
//                       f64 cost   (zeros where status != 0)
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "flatmpc/index/control.hpp"

namespace flatmpc::api {

inline constexpr std::uint32_t kRequestMagic = 0x51504D46;   // "FMPQ" on the wire
inline constexpr std::uint32_t kResponseMagic = 0x52504D46;  // "FMPR"
inline constexpr std::size_t kRequestBytes = 64;
inline constexpr std::size_t kResponseBytes = 72;

enum class FrameStatus : std::int32_t { kOk = 0, kOutsideFeasibleSet = 1, kBadRequest = 2 };

struct RequestFrame {
  std::uint32_t magic = kRequestMagic;
  std::uint32_t id = 0;
  index::StateVector x = index::StateVector::Zero();
  double psi = 0.0;
  bool magic_ok() const { return magic == kRequestMagic; }
  bool finite() const;  // x and psi
};

struct ResponseFrame {
  std::uint32_t magic = kResponseMagic;
  std::uint32_t id = 0;
  FrameStatus status = FrameStatus::kOk;
  std::int32_t region = -1;
  index::InputVector v = index::InputVector::Zero();
  double thrust = 0.0, roll = 0.0, pitch = 0.0, cost = 0.0;
};

std::array<std::uint8_t, kRequestBytes> encode(const RequestFrame& f);
std::array<std::uint8_t, kResponseBytes> encode(const ResponseFrame& f);
// Precondition: bytes.size() == kRequestBytes / kResponseBytes.
RequestFrame decode_request(std::span<const std::uint8_t> bytes);
ResponseFrame decode_response(std::span<const std::uint8_t> bytes);

// The response a server gives: bad magic or a non-finite number -> status 2;
// else the control (status 0) or status 1 outside the feasible set.
ResponseFrame response_for(const RequestFrame& request, index::EvalStatus status,
                           const index::Control& control);
ResponseFrame bad_request_response(std::uint32_t id);

}  // namespace flatmpc::api
