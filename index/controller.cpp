#include "flatmpc/flatmpc.hpp"

namespace flatmpc {

Result<Controller> Controller::open(const std::string& store_path, const std::string& locator) {
  auto loaded = index::ExplicitMpc::load(store_path);
  if (!loaded) return loaded.error();
  return Controller(std::make_shared<const index::ExplicitMpc>(std::move(loaded).value()), nullptr)
      .with_locator(locator);
}

Result<Controller> Controller::with_locator(const std::string& locator) const {
  std::shared_ptr<const index::Locator> loc = index::make_locator(locator, *mpc_);
  if (!loc)
    return index::make_error(ErrorCode::kInvalidArgument, "unknown locator '" + locator + "'");
  return Controller(mpc_, std::move(loc));
}

}  // namespace flatmpc
