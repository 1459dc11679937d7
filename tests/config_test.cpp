// The configuration parser: the paper's file yields SPEC's numbers, and each
// kind of bad file is refused with one line naming the offending field.
#include "flatmpc/partition/config.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_support.hpp"

namespace flatmpc {
namespace {

using nlohmann::json;

json paper_json() {
  std::ifstream in(testing::data_path("paper.json"));
  return json::parse(in);
}

TEST(Config, PaperFileHoldsTheSpecSetup) {
  const index::Problem& p = testing::paper_problem();
  EXPECT_EQ(p.name, "paper");
  EXPECT_DOUBLE_EQ(p.model.Ts, 0.1);
  EXPECT_DOUBLE_EQ(p.model.g, 9.81);
  EXPECT_NEAR(p.model.Tmax, 1.45 * 9.81, 1e-12);
  EXPECT_DOUBLE_EQ(p.model.eps_max, 0.1745);
  EXPECT_EQ(p.mpc.Np, 3);
  Eigen::Matrix<double, 6, 1> q;
  q << 50, 50, 50, 5, 5, 5;
  EXPECT_EQ(p.mpc.Q, Eigen::MatrixXd(q.asDiagonal()));
  EXPECT_EQ(p.mpc.R, Eigen::MatrixXd(5.0 * Eigen::Matrix3d::Identity()));
  EXPECT_EQ(p.mpc.X.rows(), 12);
  for (int i = 0; i < 3; ++i) {
    EXPECT_DOUBLE_EQ(p.mpc.X.h(i), 1.5);
    EXPECT_DOUBLE_EQ(p.mpc.X.h(3 + i), 1.0);
    EXPECT_DOUBLE_EQ(p.mpc.X.h(6 + i), 1.5);
    EXPECT_DOUBLE_EQ(p.mpc.X.h(9 + i), 1.0);
  }
  EXPECT_EQ(p.mpc.terminal_cost, index::TerminalCost::kNone);
  EXPECT_TRUE(p.mpc.P.isZero());
  EXPECT_EQ(p.mpc.terminal_set.rows(), 0);
  EXPECT_EQ(p.sv.s1, 5);
  EXPECT_EQ(p.sv.s2, 2);
}

struct BadCase {
  const char* name;
  std::function<void(json&)> mutate;
  const char* field;  // must appear in the message
};

class ConfigRefuses : public ::testing::TestWithParam<BadCase> {};

TEST_P(ConfigRefuses, WithOneLineNamingTheField) {
  json j = paper_json();
  GetParam().mutate(j);
  auto r = partition::parse_config(j.dump());
  ASSERT_FALSE(r.ok()) << "accepted: " << j.dump();
  EXPECT_EQ(r.error().code, index::ErrorCode::kBadConfig);
  EXPECT_NE(r.error().message.find(GetParam().field), std::string::npos)
      << "message: " << r.error().message;
  EXPECT_EQ(r.error().message.find('\n'), std::string::npos);
}

const BadCase kBadCases[] = {
    {"missing_model", [](json& j) { j.erase("model"); }, "model"},
    {"missing_Ts", [](json& j) { j["model"].erase("Ts"); }, "model.Ts"},
    {"Ts_string", [](json& j) { j["model"]["Ts"] = "0.1"; }, "model.Ts"},
    {"Ts_negative", [](json& j) { j["model"]["Ts"] = -0.1; }, "model.Ts"},
    {"Tmax_below_g", [](json& j) { j["model"]["Tmax"] = 9.0; }, "model.Tmax"},
    {"Tmax_equal_g", [](json& j) { j["model"]["Tmax"] = 9.81; }, "model.Tmax"},
    {"Tmax_absurd", [](json& j) { j["model"]["Tmax"] = 1e300; }, "model.Tmax"},
    {"eps_zero", [](json& j) { j["model"]["eps_max"] = 0.0; }, "model.eps_max"},
    {"eps_half_pi", [](json& j) { j["model"]["eps_max"] = 1.5707963267948966; }, "model.eps_max"},
    {"eps_null", [](json& j) { j["model"]["eps_max"] = nullptr; }, "model.eps_max"},
    {"Np_zero", [](json& j) { j["mpc"]["Np"] = 0; }, "mpc.Np"},
    {"Np_fraction", [](json& j) { j["mpc"]["Np"] = 2.5; }, "mpc.Np"},
    {"Q_short",
     [](json& j) {
       j["mpc"]["Q"] = {50, 50, 50, 5, 5};
     },
     "mpc.Q"},
    {"Q_not_pd", [](json& j) { j["mpc"]["Q"][2] = 0; }, "mpc.Q"},
    {"Q_negative", [](json& j) { j["mpc"]["Q"][4] = -5; }, "mpc.Q"},
    {"Q_full_not_symmetric",
     [](json& j) {
       json Q = json::array();
       for (int i = 0; i < 6; ++i) {
         json row = json::array();
         for (int k = 0; k < 6; ++k) row.push_back(i == k ? 10.0 : (i < k ? 1.0 : 0.0));
         Q.push_back(row);
       }
       j["mpc"]["Q"] = Q;
     },
     "mpc.Q"},
    {"R_not_pd",
     [](json& j) {
       j["mpc"]["R"] = {5, -1, 5};
     },
     "mpc.R"},
    {"R_string_entry", [](json& j) { j["mpc"]["R"][1] = "5"; }, "mpc.R[1]"},
    {"X_missing", [](json& j) { j["mpc"].erase("X"); }, "mpc.X"},
    {"X_inverted", [](json& j) { j["mpc"]["X"]["lower"][0] = 2.0; }, "mpc.X"},
    {"X_short",
     [](json& j) {
       j["mpc"]["X"]["upper"] = {1, 1, 1};
     },
     "mpc.X.upper"},
    {"terminal_cost_unknown", [](json& j) { j["mpc"]["terminal_cost"] = "lqr"; },
     "mpc.terminal_cost"},
    {"terminal_set_zero_row",
     [](json& j) {
       j["mpc"]["terminal_set"] = {{"H", {{0, 0, 0, 0, 0, 0}}}, {"h", {1}}};
     },
     "mpc.terminal_set.H[0]"},
    {"s1_too_small", [](json& j) { j["flat_input_set"]["s1"] = 3; }, "flat_input_set.s1"},
    {"s2_missing", [](json& j) { j["flat_input_set"].erase("s2"); }, "flat_input_set.s2"},
};

INSTANTIATE_TEST_SUITE_P(BadFiles, ConfigRefuses, ::testing::ValuesIn(kBadCases),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(Config, RefusesMalformedJsonAndNonFiniteNumbers) {
  auto r = partition::parse_config("{\"model\": ");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().message.find("JSON"), std::string::npos);
  // JSON has no NaN; an overflowing literal is the way a non-finite value arrives.
  std::string text = paper_json().dump();
  const std::string from = "\"Ts\":0.1";
  ASSERT_NE(text.find(from), std::string::npos);
  text.replace(text.find(from), from.size(), "\"Ts\":1e999");
  auto inf = partition::parse_config(text);
  ASSERT_FALSE(inf.ok());
  // The JSON reader refuses the overflow itself, before any field is read;
  // the message quotes the offending literal.
  EXPECT_NE(inf.error().message.find("1e999"), std::string::npos) << inf.error().message;
  EXPECT_EQ(inf.error().message.find('\n'), std::string::npos);
}

TEST(Config, MissingFileIsAnIoError) {
  auto r = partition::load_config("/nonexistent/paper.json");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.error().code, index::ErrorCode::kIo);
  EXPECT_NE(r.error().message.find("/nonexistent/paper.json"), std::string::npos);
}

TEST(Config, RiccatiTerminalCostSolvesTheDare) {
  json j = paper_json();
  j["mpc"]["terminal_cost"] = "riccati";
  j["mpc"]["terminal_set"] = {{"lower", {-1, -1, -1, -0.5, -0.5, -0.5}},
                              {"upper", {1, 1, 1, 0.5, 0.5, 0.5}}};
  auto r = partition::parse_config(j.dump());
  ASSERT_TRUE(r.ok()) << r.error().message;
  const index::Problem& p = r.value();
  EXPECT_EQ(p.mpc.terminal_set.rows(), 12);
  const Eigen::MatrixXd A = index::state_matrix(p.model), B = index::input_matrix(p.model);
  const Eigen::MatrixXd& P = p.mpc.P;
  const Eigen::MatrixXd Q = p.mpc.Q, R = p.mpc.R;
  const Eigen::MatrixXd residual =
      Q + A.transpose() * P * A -
      A.transpose() * P * B * (R + B.transpose() * P * B).inverse() * B.transpose() * P * A - P;
  EXPECT_LE(residual.cwiseAbs().maxCoeff(), 1e-9 * P.cwiseAbs().maxCoeff());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(P).eigenvalues().minCoeff(), 0.0);
}

}  // namespace
}  // namespace flatmpc
