// The store loader on hostile bytes: decode_store and, when it accepts,
// rebuilding every region's laws (ExplicitMpc::from_data) and answering one
// query. Each input runs twice: as given (magic, version, sizes and checksum
// must be refused cleanly), and with the header repaired (right magic,
// version, payload size and checksum) so that mutations reach the payload
// decoder instead of stopping at the checksum.
#include <cstring>
#include <vector>

#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/store.hpp"
#include "fuzz_target.hpp"

namespace {

void load(std::span<const std::uint8_t> bytes) {
  using namespace flatmpc::index;
  StoreFileInfo info;
  auto data = decode_store(bytes, &info);
  if (!data) return;
  auto mpc = ExplicitMpc::from_data(std::move(data).value(), info);
  if (!mpc || mpc.value().regions().empty()) return;
  const auto locator = make_locator("linear", mpc.value());
  Control c;
  evaluate(mpc.value(), *locator, mpc.value().regions().front().lower, 0.1, LookupMode::kNearest,
           &c);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  load({data, size});
  constexpr std::size_t kHeader = 48;
  if (size < kHeader) return 0;
  std::vector<std::uint8_t> fixed(data, data + size);
  const std::uint32_t version = flatmpc::index::kStoreFormatVersion;
  const std::uint64_t payload = size - kHeader;
  const std::uint64_t checksum =
      flatmpc::index::fnv1a64(std::span<const std::uint8_t>(fixed).subspan(kHeader));
  std::memcpy(fixed.data(), "FMPCSTOR", 8);
  std::memcpy(fixed.data() + 8, &version, 4);
  std::memcpy(fixed.data() + 16, &payload, 8);
  std::memcpy(fixed.data() + 24, &checksum, 8);
  load(fixed);
  return 0;
}
