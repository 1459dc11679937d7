#include "eval_command.hpp"

#include <cmath>
#include <iostream>
#include <optional>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/partition/config.hpp"

#include <istream>
#include <ostream>
#include <string>

namespace flatmpc::app {

EvalStreamSummary run_eval_stream(std::istream& in, std::ostream& out, const Evaluator& evaluate,
                                  std::size_t max_line_bytes) {
  EvalStreamSummary summary;
  std::string line;
  while (std::getline(in, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    ++summary.lines;
    nlohmann::ordered_json answer;
    if (line.size() > max_line_bytes) {
      answer = api::error_to_json(api::kBadRequest,
                                  "line longer than " + std::to_string(max_line_bytes) + " bytes");
    } else if (auto q = api::parse_control_query(line); !q) {
      answer = api::error_to_json(api::kBadRequest, q.error().message);
    } else {
      index::Control control;
      answer = api::answer_to_json(evaluate(q.value(), &control), control);
    }
    if (answer.contains("error")) {
      ++summary.errors;
    } else {
      ++summary.answered;
    }
    out << answer.dump() << '\n';
  }
  out.flush();
  return summary;
}

}  // namespace flatmpc::app

namespace flatmpc::app {
namespace {

int answer_one(const std::string& x_text, double psi, const std::string& mode,
               const Evaluator& evaluate) {
  std::string error;
  auto x = parse_state(x_text, &error);
  if (!x) return fail("eval", "--x: " + error, kExitUsage);
  api::ControlQuery q;
  q.x = *x;
  q.psi = psi;
  q.mode = mode == "nearest" ? index::LookupMode::kNearest : index::LookupMode::kStrict;
  index::Control control;
  const index::EvalStatus status = evaluate(q, &control);
  std::cout << api::answer_to_json(status, control).dump() << '\n';
  return status == index::EvalStatus::kOk ? kExitOk : kExitFailure;
}

}  // namespace

int run_eval(const EvalArgs& a) {
  const std::string cmd = "eval";
  if (a.store.empty() == a.config.empty()) {
    return fail(cmd, "give exactly one of --store or --config", kExitUsage);
  }
  if (!std::isfinite(a.psi)) return fail(cmd, "--psi must be finite", kExitUsage);
  Evaluator evaluate;
  std::optional<index::OnlineMpc> online;
  std::optional<index::ExplicitMpc> explicit_mpc;
  std::unique_ptr<index::Locator> locator;
  if (!a.config.empty()) {
    if (!a.locator.empty() && a.locator != "online_qp") {
      return fail(cmd, "with --config the only locator is online_qp (no store is loaded)",
                  kExitUsage);
    }
    auto problem = partition::load_config(a.config);
    if (!problem) return fail(cmd, problem.error().message);
    auto mpc = index::OnlineMpc::create(problem.value());
    if (!mpc) return fail(cmd, mpc.error().message);
    online.emplace(std::move(mpc).value());
    evaluate = [&](const api::ControlQuery& q, index::Control* c) {
      return online->evaluate(q.x, q.psi, q.mode, c);
    };
  } else {
    auto mpc = index::ExplicitMpc::load(a.store);
    if (!mpc) return fail(cmd, mpc.error().message);
    explicit_mpc.emplace(std::move(mpc).value());
    const std::string name = a.locator.empty() ? index::kDefaultLocator : a.locator;
    locator = index::make_locator(name, *explicit_mpc);
    if (!locator) {
      std::string names;
      for (const auto& n : index::locator_names()) names += (names.empty() ? "" : ", ") + n;
      return fail(cmd, "unknown locator \"" + name + "\" (available: " + names + ")", kExitUsage);
    }
    evaluate = [&](const api::ControlQuery& q, index::Control* c) {
      return index::evaluate(*explicit_mpc, *locator, q.x, q.psi, q.mode, c, q.hint.value_or(-1),
                             index::Detail::kPlan);
    };
  }
  if (a.x.empty()) {
    run_eval_stream(std::cin, std::cout, evaluate);
    return kExitOk;
  }
  return answer_one(a.x, a.psi, a.mode, evaluate);
}

}  // namespace flatmpc::app
