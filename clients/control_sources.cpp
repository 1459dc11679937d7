#include "flatmpc/client/control_sources.hpp"

#include <chrono>

#include <memory>
#include "flatmpc/client/answer_check.hpp"

namespace flatmpc::client {
namespace {

using Clock = std::chrono::steady_clock;

double nanoseconds_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::nano>(Clock::now() - t0).count();
}

}  // namespace

ControlSource embedded_source(const Controller& controller, index::LookupMode mode) {
  // One answer reused from step to step, so that the timed call finds its
  // plan's storage allocated (as a vehicle's loop would) instead of timing a
  // fresh heap page now and then; the copy handed out is made untimed.
  auto scratch = std::make_shared<index::Control>();
  return [&controller, mode, scratch](const index::StateVector& x, double psi, int hint,
                                      double* lookup_ns) -> SourceAnswer {
    const auto t0 = Clock::now();
    const index::EvalStatus status = controller.evaluate(x, psi, scratch.get(), mode, hint);
    *lookup_ns = nanoseconds_since(t0);
    if (status != index::EvalStatus::kOk) return std::optional<index::Control>();
    return std::optional<index::Control>(*scratch);
  };
}

ControlSource online_source(index::OnlineMpc mpc, index::LookupMode mode) {
  auto solver = std::make_shared<index::OnlineMpc>(std::move(mpc));
  auto scratch = std::make_shared<index::Control>();  // as in embedded_source
  return [solver, mode, scratch](const index::StateVector& x, double psi, int,
                                 double* lookup_ns) -> SourceAnswer {
    const auto t0 = Clock::now();
    const index::EvalStatus status = solver->evaluate(x, psi, mode, scratch.get());
    *lookup_ns = nanoseconds_since(t0);
    const index::Control& c = *scratch;
    if (status == index::EvalStatus::kFailed)
      return index::make_error(index::ErrorCode::kUnsupported,
                               "the online QP solver hit its iteration limit");
    if (status != index::EvalStatus::kOk) return std::optional<index::Control>();
    return std::optional<index::Control>(c);
  };
}

ControlSource remote_source(ControlClient& client, index::LookupMode mode,
                            const index::Model* model) {
  return [&client, mode, model](const index::StateVector& x, double psi, int hint,
                                double* lookup_ns) -> SourceAnswer {
    api::ControlQuery q;
    q.x = x;
    q.psi = psi;
    q.mode = mode;
    if (hint >= 0) q.hint = hint;
    const auto t0 = Clock::now();
    auto reply = client.control(q);
    *lookup_ns = nanoseconds_since(t0);
    if (!reply) return reply.error();
    if (reply.value().status != index::EvalStatus::kOk) return std::optional<index::Control>();
    if (model) {
      if (auto s = check_answer(reply.value().control, *model, psi); !s)
        return index::make_error(s.error().code, client.url() + ": " + s.error().message);
    }
    return std::optional<index::Control>(std::move(reply).value().control);
  };
}

ControlSource with_fallback(ControlSource primary, ControlSource backup,
                            std::function<void(const index::Error&)> on_switch) {
  auto failed = std::make_shared<bool>(false);
  return [=](const index::StateVector& x, double psi, int hint, double* lookup_ns) {
    if (!*failed) {
      SourceAnswer a = primary(x, psi, hint, lookup_ns);
      if (a) return a;
      *failed = true;
      if (on_switch) on_switch(a.error());
      hint = -1;  // the backup's regions need not be numbered like the server's
    }
    return backup(x, psi, hint, lookup_ns);
  };
}

}  // namespace flatmpc::client
