#include "server_state.hpp"

#include <malloc.h>

#include <cstdio>

#include "flatmpc/index/checksum_text.hpp"
#include "flatmpc/index/store.hpp"

namespace flatmpc::server {

EvalStatus Snapshot::answer(const StateVector& x, double psi, LookupMode mode, int hint,
                            Detail detail, Control* out) const {
  if (!quadcopter()) return EvalStatus::kInvalidInput;
  if (hint >= 0) return walk->evaluate(x, psi, out, mode, hint, detail);
  return cold->evaluate(x, psi, out, mode, -1, detail);
}

long long Snapshot::regions() const {
  return quadcopter() ? static_cast<long long>(cold->regions()) : solution->num_regions();
}

std::string Snapshot::locator_name() const {
  return quadcopter() ? cold->locator().name() : "rtree";
}

index::Result<std::shared_ptr<const Snapshot>> open_snapshot(const std::string& path,
                                                             const std::string& locator,
                                                             unsigned long long generation) {
  if (index::peek_store_kind(path) != index::ProblemKind::kQuadcopter) {
    if (!locator.empty() && locator != index::kDefaultLocator && locator != "rtree")
      return index::make_error(index::ErrorCode::kInvalidArgument,
                               "an mpqp or lti store is located by its R-tree (--locator rtree)");
    auto s = index::ExplicitSolution::load(path);
    if (!s) return s.error();
    auto snap = std::make_shared<Snapshot>();
    snap->solution = std::make_shared<const index::ExplicitSolution>(std::move(s).value());
    const auto& info = snap->solution->file_info();
    snap->path = path;
    snap->checksum = index::checksum_text(info.checksum);
    snap->bytes = static_cast<long long>(info.bytes);
    snap->generation = generation;
    return std::shared_ptr<const Snapshot>(std::move(snap));
  }
  auto cold = Controller::open(path, locator.empty() ? index::kDefaultLocator : locator);
  if (!cold) return cold.error();
  // The grid walks from a hint itself; other cold locators get the walk.
  auto walk = cold.value().locator().name() == "grid" ? Result<Controller>(cold.value())
                                                      : cold.value().with_locator("walk");
  if (!walk) return walk.error();
  const auto& info = cold.value().mpc().file_info();
  const std::string checksum = index::checksum_text(info.checksum);
  return std::make_shared<const Snapshot>(Snapshot{std::move(cold).value(), std::move(walk).value(),
                                                   nullptr, path, checksum,
                                                   static_cast<long long>(info.bytes), generation});
}

index::Status ServerState::load(const std::string& path) {
  auto snapshot = open_snapshot(path, options_.locator, ++loads_);
  if (!snapshot) return snapshot.error();
  std::shared_ptr<const Snapshot> fresh = std::move(snapshot).value();
  {
    std::lock_guard lock(mutex_);
    std::swap(snapshot_, fresh);
  }
  fresh.reset();  // the old store, once unused (outside the lock)
  // Loading frees far more than it keeps (the decoded file, the laws'
  // factorisations, the locators' build state); glibc keeps those pages
  // until asked to give them back.
  malloc_trim(0);
  return index::Ok{};
}

}  // namespace flatmpc::server
