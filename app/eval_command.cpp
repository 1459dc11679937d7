#include "eval_command.hpp"

#include <cmath>
#include <functional>
#include <iostream>
#include <optional>

#include "cli_util.hpp"
#include "commands.hpp"
#include "flatmpc/index/explicit_mpc.hpp"
#include "flatmpc/index/explicit_solution.hpp"
#include "flatmpc/index/locator.hpp"
#include "flatmpc/index/online_mpc.hpp"
#include "flatmpc/index/qp_solver.hpp"
#include "flatmpc/index/store.hpp"
#include "flatmpc/partition/config.hpp"

#include <istream>
#include <ostream>
#include <string>

namespace flatmpc::app {
namespace {

// A line of the quadcopter's stream: {"x": [...], ...}, or, as for every
// problem kind (SPEC section 13), {"theta": [...]} with theta = x.
index::Result<api::ControlQuery> quadcopter_query(const std::string& line) {
  auto body = api::parse_json_body(line);
  if (!body) return body.error();
  nlohmann::json& b = body.value();
  if (b.is_object() && b.contains("theta") && !b.contains("x")) {
    b["x"] = b["theta"];
    b.erase("theta");
  }
  return api::parse_control_query(b);
}

}  // namespace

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
    } else if (auto q = quadcopter_query(line); !q) {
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

// A problem of kind mpqp or lti: the explicit solution of a store, or the
// online QP of a configuration (region -1). th has num_parameters entries.
using Solver = std::function<index::EvalStatus(const index::ParamVector&, index::SolutionAnswer*)>;

int eval_general(const EvalArgs& a, int num_parameters, const Solver& solve) {
  const std::string cmd = "eval";
  if (!a.x.empty()) return fail(cmd, "--x is the quadcopter's state: give --theta", kExitUsage);
  if (!a.theta.empty()) {
    std::string error;
    auto th = parse_parameter(a.theta, num_parameters, &error);
    if (!th) return fail(cmd, "--theta: " + error, kExitUsage);
    index::SolutionAnswer answer;
    const index::EvalStatus status = solve(*th, &answer);
    std::cout << api::solve_answer_to_json(status, answer).dump() << '\n';
    return status == index::EvalStatus::kOk ? kExitOk : kExitFailure;
  }
  std::string line;
  while (std::getline(std::cin, line)) {
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    nlohmann::ordered_json answer;
    if (line.size() > 1 << 20) {
      answer = api::error_to_json(api::kBadRequest, "line longer than 1048576 bytes");
    } else if (auto th = api::parse_solve_query(line, num_parameters); !th) {
      answer = api::error_to_json(api::kBadRequest, th.error().message);
    } else {
      index::SolutionAnswer out;
      answer = api::solve_answer_to_json(solve(th.value(), &out), out);
    }
    std::cout << answer.dump() << '\n';
  }
  std::cout.flush();
  return kExitOk;
}

int eval_general_store(const EvalArgs& a) {
  if (!a.locator.empty() && a.locator != "rtree") {
    return fail("eval", "an mpqp or lti store is located by its R-tree (--locator rtree)",
                kExitUsage);
  }
  auto loaded = index::ExplicitSolution::load(a.store);
  if (!loaded) return fail("eval", loaded.error().message);
  const index::ExplicitSolution& s = loaded.value();
  return eval_general(
      a, s.num_parameters(),
      [&](const index::ParamVector& th, index::SolutionAnswer* out) { return s.solve(th, out); });
}

int eval_general_config(const EvalArgs& a, const index::GeneralProblem& problem) {
  auto q = index::condensed(problem);
  if (!q) return fail("eval", q.error().message);
  const index::CondensedMpqp& mpqp = q.value();
  auto qp = index::DenseQpSolver::create(mpqp.H, mpqp.G);
  if (!qp) return fail("eval", qp.error().message);
  const int outputs = problem.num_outputs();
  return eval_general(a, mpqp.num_parameters(),
                      [&](const index::ParamVector& th, index::SolutionAnswer* out) {
                        if (th.size() != mpqp.num_parameters() || !th.allFinite())
                          return index::EvalStatus::kInvalidInput;
                        if (mpqp.domain.max_violation(th) > index::kBoundaryTolerance)
                          return index::EvalStatus::kOutsideFeasibleSet;
                        switch (qp.value().solve(mpqp.linear_term(th), mpqp.w + mpqp.S * th)) {
                          case index::QpOutcome::kOptimal:
                            break;
                          case index::QpOutcome::kInfeasible:
                            return index::EvalStatus::kOutsideFeasibleSet;
                          case index::QpOutcome::kIterationLimit:
                            return index::EvalStatus::kFailed;
                        }
                        out->region = -1;
                        out->z = qp.value().z().head(outputs);
                        out->cost = mpqp.cost(th, qp.value().z());
                        return index::EvalStatus::kOk;
                      });
}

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
  if (!a.store.empty() && index::peek_store_kind(a.store) != index::ProblemKind::kQuadcopter)
    return eval_general_store(a);
  if (!a.x.empty() && !a.theta.empty())
    return fail(cmd, "give --x or --theta, not both", kExitUsage);
  // For the quadcopter th is x.
  const std::string x_text = a.x.empty() ? a.theta : a.x;
  Evaluator evaluate;
  std::optional<index::OnlineMpc> online;
  std::optional<index::ExplicitMpc> explicit_mpc;
  std::unique_ptr<index::Locator> locator;
  if (!a.config.empty()) {
    if (!a.locator.empty() && a.locator != "online_qp") {
      return fail(cmd, "with --config the only locator is online_qp (no store is loaded)",
                  kExitUsage);
    }
    auto config = partition::load_problem_config(a.config);
    if (!config) return fail(cmd, config.error().message);
    if (config.value().kind != index::ProblemKind::kQuadcopter)
      return eval_general_config(a, config.value().general);
    auto mpc = index::OnlineMpc::create(config.value().quadcopter);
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
  if (x_text.empty()) {
    run_eval_stream(std::cin, std::cout, evaluate);
    return kExitOk;
  }
  return answer_one(x_text, a.psi, a.mode, evaluate);
}

}  // namespace flatmpc::app
