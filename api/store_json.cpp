#include "flatmpc/api/store_json.hpp"

#include <cstdio>

#include "flatmpc/index/checksum_text.hpp"

namespace flatmpc::api {
namespace {

using nlohmann::ordered_json;

template <typename M>
ordered_json rows(const M& m) {
  ordered_json out = ordered_json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    ordered_json row = ordered_json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    out.push_back(std::move(row));
  }
  return out;
}

template <typename V>
ordered_json vec(const V& v) {
  ordered_json out = ordered_json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(v(i));
  return out;
}

ordered_json polytope(const index::Polytope& p) {
  return {{"H", rows(p.H)}, {"h", vec(p.h)}};
}

}  // namespace

ordered_json store_to_json(const index::ExplicitMpc& mpc) {
  const index::Problem& p = mpc.problem();
  const index::CondensedMpqp& q = mpc.mpqp();
  const std::string checksum = index::checksum_text(mpc.file_info().checksum);
  ordered_json problem = {
      {"name", p.name},
      {"Ts", p.model.Ts},
      {"g", p.model.g},
      {"Tmax", p.model.Tmax},
      {"eps_max", p.model.eps_max},
      {"Np", p.mpc.Np},
      {"A", rows(index::state_matrix(p.model))},
      {"B", rows(index::input_matrix(p.model))},
      {"Q", rows(p.mpc.Q)},
      {"R", rows(p.mpc.R)},
      {"X", polytope(p.mpc.X)},
      {"terminal_cost", p.mpc.terminal_cost == index::TerminalCost::kRiccati ? "riccati" : "none"},
      {"P", rows(p.mpc.P)},
      {"terminal_set", p.mpc.terminal_set.rows() ? polytope(p.mpc.terminal_set) : ordered_json()},
  };
  return {{"regions", mpc.regions().size()},
          {"distinct_laws",
           {{"plans", mpc.distinct_plans()}, {"first_moves", mpc.distinct_first_moves()}}},
          {"dimensions",
           {{"state", index::kStateDim},
            {"input", index::kInputDim},
            {"decision", q.num_decisions()},
            {"constraints", q.num_constraints()}}},
          {"horizon", p.mpc.Np},
          {"problem", std::move(problem)},
          {"S_v",
           {{"s1", p.sv.s1},
            {"s2", p.sv.s2},
            {"vertices", rows(p.sv.vertices)},
            {"H", rows(p.sv.facets.H)},
            {"h", vec(p.sv.facets.h)}}},
          {"store_bytes", mpc.file_info().bytes},
          {"format_version", mpc.file_info().version},
          {"checksum", checksum}};
}

ordered_json store_to_json(const index::ExplicitSolution& s) {
  const index::GeneralProblem& g = s.problem();
  const index::CondensedMpqp& q = s.mpqp();
  ordered_json problem;
  if (g.kind == index::ProblemKind::kLti) {
    const index::LtiProblem& l = g.lti;
    problem = {{"A", rows(l.A)},
               {"B", rows(l.B)},
               {"Q", rows(l.Q)},
               {"R", rows(l.R)},
               {"N", l.N},
               {"xmin", vec(l.xmin)},
               {"xmax", vec(l.xmax)},
               {"umin", vec(l.umin)},
               {"umax", vec(l.umax)},
               {"P", l.riccati    ? ordered_json("riccati")
                     : l.P.size() ? rows(l.P)
                                  : ordered_json()},
               {"terminal_set", l.terminal_h.size() ? ordered_json{{"H", rows(l.terminal_H)},
                                                                   {"h", vec(l.terminal_h)}}
                                                    : ordered_json()}};
  } else {
    const index::MpqpProblem& p = g.mpqp;
    problem = {{"H", rows(p.H)},
               {"f", vec(p.f)},
               {"F", rows(p.F)},
               {"A", rows(p.A)},
               {"b", vec(p.b)},
               {"B", rows(p.B)},
               {"thmin", vec(p.thmin)},
               {"thmax", vec(p.thmax)},
               {"Ath", rows(p.Ath)},
               {"bth", vec(p.bth)},
               {"outputs", p.num_outputs()}};
  }
  return {{"kind", index::to_string(g.kind)},
          {"name", g.name},
          {"regions", s.num_regions()},
          {"dimensions",
           {{"parameters", s.num_parameters()},
            {"decisions", q.num_decisions()},
            {"constraints", q.num_constraints()},
            {"outputs", s.num_outputs()}}},
          {"problem", std::move(problem)},
          {"store_bytes", s.file_info().bytes},
          {"format_version", s.file_info().version},
          {"checksum", index::checksum_text(s.file_info().checksum)}};
}

ordered_json region_to_json(const index::ExplicitMpc& mpc, int id) {
  const index::Region& r = mpc.regions()[id];
  ordered_json active = ordered_json::array();
  for (int a : r.active) active.push_back(a);
  ordered_json neighbors = ordered_json::array();
  for (int n : r.neighbors) neighbors.push_back(n);
  return {{"id", id},
          {"active_set", std::move(active)},
          {"H", rows(r.H)},
          {"h", vec(r.h)},
          {"F", rows(r.F)},
          {"mu", vec(r.mu)},
          {"lower", vec(r.lower)},
          {"upper", vec(r.upper)},
          {"neighbors", std::move(neighbors)}};
}

}  // namespace flatmpc::api
