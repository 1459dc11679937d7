// Internal to the index library: the grid-seeded walk, the default cold
// locator ("grid"). make_locator() builds it.
#pragma once

#include <memory>

#include "flatmpc/index/locator.hpp"

namespace flatmpc::index::internal {

std::unique_ptr<Locator> make_grid_locator(const ExplicitMpc& mpc);

}  // namespace flatmpc::index::internal
