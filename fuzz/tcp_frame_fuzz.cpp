// The binary protocol's decoders on hostile bytes. The input is a stream cut
// into 64-byte request frames as the server reads it: each is decoded,
// answered as the server would (status 2 for a bad magic or a non-finite
// number), and must re-encode to exactly its own bytes; the answer must
// decode to what was encoded. A 72-byte window of the input also goes
// through the client's response decoder.
#include <cstdlib>
#include <cstring>

#include "flatmpc/api/tcp_frame.hpp"
#include "fuzz_target.hpp"

namespace {

void check(bool ok) {
  if (!ok) std::abort();  // a broken invariant is a finding
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace flatmpc;
  for (std::size_t at = 0; at + api::kRequestBytes <= size; at += api::kRequestBytes) {
    const std::span<const std::uint8_t> bytes(data + at, api::kRequestBytes);
    const api::RequestFrame f = api::decode_request(bytes);
    const auto again = api::encode(f);
    check(std::memcmp(again.data(), bytes.data(), bytes.size()) == 0);
    api::ResponseFrame r;
    if (!f.magic_ok() || !f.finite()) {
      r = api::bad_request_response(f.id);
      check(r.status == api::FrameStatus::kBadRequest && r.region == -1);
    } else {
      index::Control c;
      c.region = static_cast<int>(f.id % 1000);
      c.v = f.x.head<3>();
      c.u.thrust = f.psi;
      r = api::response_for(f, index::EvalStatus::kOk, c);
    }
    const auto wire = api::encode(r);
    const api::ResponseFrame back = api::decode_response(wire);
    check(back.id == r.id && back.status == r.status && back.region == r.region);
  }
  if (size >= api::kResponseBytes) {
    const api::ResponseFrame r = api::decode_response({data, api::kResponseBytes});
    const auto again = api::encode(r);
    check(std::memcmp(again.data(), data, api::kResponseBytes) == 0);
  }
  return 0;
}
