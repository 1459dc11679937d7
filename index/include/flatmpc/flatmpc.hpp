// flatmpc's embeddable facade (SPEC section 7): open a region store, choose a
// locator, and evaluate (x, psi) -> region, v, u = phi_psi(v), cost.
//
//   auto ctl = flatmpc::Controller::open("data/paper.fmpc");  // default locator
//   if (!ctl) { std::cerr << ctl.error().message << '\n'; return 1; }
//   flatmpc::StateVector x;
//   x << 1.2, -1.0, 0.8, 0, 0, 0;                                // m, m/s
//   flatmpc::Control c;
//   if (ctl.value().evaluate(x, /*psi=*/0.0, &c) == flatmpc::EvalStatus::kOk)
//     use(c.region, c.v, c.u.thrust, c.u.roll, c.u.pitch, c.cost);
//
// A vehicle that queries along its trajectory opens the store with the "walk"
// locator and passes its previous region as the hint.
//
// Needs Eigen and Boost only. A Controller is immutable once opened: one
// instance is safe for any number of concurrent readers. Copies share the
// loaded store and the locator.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "flatmpc/index/control.hpp"
#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/status.hpp"

namespace flatmpc {

using index::Control;
using index::Detail;
using index::ErrorCode;
using index::EvalStatus;
using index::LookupMode;
using index::Result;
using index::StateVector;

class Controller {
 public:
  // Loads the store (checksum and format checked; nothing half-loaded) and
  // builds the named locator (see locator_names()).
  static Result<Controller> open(const std::string& store_path,
                                 const std::string& locator = index::kDefaultLocator);

  // The control at state x (m, m/s) and yaw psi (rad). hint: a region id to
  // start from (the previous answer's region; "walk" and "grid" use it), -1 none.
  // kOk fills out; kOutsideFeasibleSet in strict mode leaves it untouched;
  // nearest mode always answers (fallback = true outside); kInvalidInput
  // (out untouched) when x or psi is not finite.
  // detail: Detail::kPlan also fills out->sequence with the whole plan
  // (about 3 us more).
  EvalStatus evaluate(const StateVector& x, double psi, Control* out,
                      LookupMode mode = LookupMode::kStrict, int hint = -1,
                      Detail detail = Detail::kFirstMove) const {
    return index::evaluate(*mpc_, *locator_, x, psi, mode, out, hint, detail);
  }

  // The same store with another locator (the store is shared, not reloaded).
  Result<Controller> with_locator(const std::string& locator) const;

  const index::ExplicitMpc& mpc() const { return *mpc_; }
  const index::Locator& locator() const { return *locator_; }
  std::size_t regions() const { return mpc_->regions().size(); }
  static std::vector<std::string> locator_names() { return index::locator_names(); }

 private:
  Controller(std::shared_ptr<const index::ExplicitMpc> mpc,
             std::shared_ptr<const index::Locator> locator)
      : mpc_(std::move(mpc)), locator_(std::move(locator)) {}
  std::shared_ptr<const index::ExplicitMpc> mpc_;
  std::shared_ptr<const index::Locator> locator_;  // refers to *mpc_
};

}  // namespace flatmpc
