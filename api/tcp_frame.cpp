#include "flatmpc/api/tcp_frame.hpp"

#include <bit>
#include <cmath>
#include <cstring>

namespace flatmpc::api {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the frame codec copies little-endian words as they are in memory");

template <typename T>
void put(std::uint8_t* out, std::size_t& at, T value) {
  std::memcpy(out + at, &value, sizeof value);
  at += sizeof value;
}

template <typename T>
T get(const std::uint8_t* in, std::size_t& at) {
  T value;
  std::memcpy(&value, in + at, sizeof value);
  at += sizeof value;
  return value;
}

}  // namespace

bool RequestFrame::finite() const {
  return x.allFinite() && std::isfinite(psi);
}

std::array<std::uint8_t, kRequestBytes> encode(const RequestFrame& f) {
  std::array<std::uint8_t, kRequestBytes> out{};
  std::size_t at = 0;
  put(out.data(), at, f.magic);
  put(out.data(), at, f.id);
  for (int i = 0; i < index::kStateDim; ++i) put(out.data(), at, f.x(i));
  put(out.data(), at, f.psi);
  return out;
}

std::array<std::uint8_t, kResponseBytes> encode(const ResponseFrame& f) {
  std::array<std::uint8_t, kResponseBytes> out{};
  std::size_t at = 0;
  put(out.data(), at, f.magic);
  put(out.data(), at, f.id);
  put(out.data(), at, static_cast<std::int32_t>(f.status));
  put(out.data(), at, f.region);
  for (int i = 0; i < index::kInputDim; ++i) put(out.data(), at, f.v(i));
  put(out.data(), at, f.thrust);
  put(out.data(), at, f.roll);
  put(out.data(), at, f.pitch);
  put(out.data(), at, f.cost);
  return out;
}

RequestFrame decode_request(std::span<const std::uint8_t> bytes) {
  RequestFrame f;
  std::size_t at = 0;
  f.magic = get<std::uint32_t>(bytes.data(), at);
  f.id = get<std::uint32_t>(bytes.data(), at);
  for (int i = 0; i < index::kStateDim; ++i) f.x(i) = get<double>(bytes.data(), at);
  f.psi = get<double>(bytes.data(), at);
  return f;
}

ResponseFrame decode_response(std::span<const std::uint8_t> bytes) {
  ResponseFrame f;
  std::size_t at = 0;
  f.magic = get<std::uint32_t>(bytes.data(), at);
  f.id = get<std::uint32_t>(bytes.data(), at);
  f.status = static_cast<FrameStatus>(get<std::int32_t>(bytes.data(), at));
  f.region = get<std::int32_t>(bytes.data(), at);
  for (int i = 0; i < index::kInputDim; ++i) f.v(i) = get<double>(bytes.data(), at);
  f.thrust = get<double>(bytes.data(), at);
  f.roll = get<double>(bytes.data(), at);
  f.pitch = get<double>(bytes.data(), at);
  f.cost = get<double>(bytes.data(), at);
  return f;
}

ResponseFrame bad_request_response(std::uint32_t id) {
  ResponseFrame r;
  r.id = id;
  r.status = FrameStatus::kBadRequest;
  return r;
}

ResponseFrame response_for(const RequestFrame& request, index::EvalStatus status,
                           const index::Control& control) {
  if (!request.magic_ok() || !request.finite() || status == index::EvalStatus::kInvalidInput)
    return bad_request_response(request.id);
  ResponseFrame r;
  r.id = request.id;
  if (status != index::EvalStatus::kOk) {
    r.status = FrameStatus::kOutsideFeasibleSet;
    return r;
  }
  r.region = control.region;
  r.v = control.v;
  r.thrust = control.u.thrust;
  r.roll = control.u.roll;
  r.pitch = control.u.pitch;
  r.cost = control.cost;
  return r;
}

}  // namespace flatmpc::api
