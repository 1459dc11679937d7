// `flatmpc eval`'s JSON-lines contract and the JSON codec: every line gets one
// answer equal to a direct solve; bad lines get an error object and the
// stream goes on.
#include "eval_command.hpp"

#include <gtest/gtest.h>

#include <sstream>

#include "cli_util.hpp"
#include "flatmpc/index/online_mpc.hpp"
#include "test_support.hpp"

namespace flatmpc {
namespace {

using nlohmann::json;

TEST(EvalStream, AnswersEachLineAndSurvivesBadOnes) {
  auto created = index::OnlineMpc::create(testing::paper_problem());
  ASSERT_TRUE(created.ok());
  index::OnlineMpc& mpc = created.value();
  const app::Evaluator evaluate = [&](const api::ControlQuery& q, index::Control* c) {
    return mpc.evaluate(q.x, q.psi, q.mode, c);
  };
  std::istringstream in(
      "{\"x\":[0.3,-0.2,0.1,0.05,0,0],\"psi\":0.5}\n"
      "\n"
      "not json\n"
      "{\"x\":[1,2,3]}\n"
      "{\"x\":[1.5,1.5,1.5,1,1,1]}\n"
      "{\"x\":[1.5,1.5,1.5,1,1,1],\"mode\":\"nearest\"}\n"
      "{\"x\":[0,0,0,0,0,0],\"mode\":\"fast\"}\n"
      "{\"x\":[0,0,0,0,0,\"a\"]}\n"
      "[1,2]\n");
  std::ostringstream out;
  const app::EvalStreamSummary sum = app::run_eval_stream(in, out, evaluate);
  EXPECT_EQ(sum.lines, 8);
  EXPECT_EQ(sum.answered, 2);
  EXPECT_EQ(sum.errors, 6);

  std::istringstream lines(out.str());
  std::vector<json> answers;
  for (std::string l; std::getline(lines, l);) answers.push_back(json::parse(l));
  ASSERT_EQ(answers.size(), 8u);

  // Line 1 equals a direct solve.
  index::StateVector x;
  x << 0.3, -0.2, 0.1, 0.05, 0, 0;
  index::Control c;
  ASSERT_EQ(mpc.evaluate(x, 0.5, index::LookupMode::kStrict, &c), index::EvalStatus::kOk);
  const json& a = answers[0];
  EXPECT_EQ(a["region"], -1);
  EXPECT_EQ(a["fallback"], false);
  for (int i = 0; i < 3; ++i) EXPECT_DOUBLE_EQ(a["v"][i].get<double>(), c.v(i));
  EXPECT_DOUBLE_EQ(a["u"]["thrust"].get<double>(), c.u.thrust);
  EXPECT_DOUBLE_EQ(a["u"]["roll"].get<double>(), c.u.roll);
  EXPECT_DOUBLE_EQ(a["u"]["pitch"].get<double>(), c.u.pitch);
  EXPECT_DOUBLE_EQ(a["cost"].get<double>(), c.cost);
  ASSERT_EQ(a["sequence"].size(), 3u);
  EXPECT_DOUBLE_EQ(a["sequence"][2][1].get<double>(), c.sequence(7));

  EXPECT_EQ(answers[1]["error"]["code"], "bad_request");
  EXPECT_EQ(answers[2]["error"]["code"], "bad_request");
  EXPECT_EQ(answers[3]["error"]["code"], "outside_feasible_set");
  EXPECT_EQ(answers[4]["fallback"], true);
  EXPECT_EQ(answers[5]["error"]["code"], "bad_request");
  EXPECT_NE(answers[5]["error"]["message"].get<std::string>().find("mode"), std::string::npos);
  EXPECT_NE(answers[6]["error"]["message"].get<std::string>().find("x"), std::string::npos);
  EXPECT_EQ(answers[7]["error"]["code"], "bad_request");
}

// SPEC section 13: every kind reads {"theta": [...]} lines; the quadcopter's
// theta is x, answered exactly as the {"x": [...]} line.
TEST(EvalStream, TheQuadcoptersThetaIsX) {
  auto created = index::OnlineMpc::create(testing::paper_problem());
  ASSERT_TRUE(created.ok());
  index::OnlineMpc& mpc = created.value();
  const app::Evaluator evaluate = [&](const api::ControlQuery& q, index::Control* c) {
    return mpc.evaluate(q.x, q.psi, q.mode, c);
  };
  std::istringstream in(
      "{\"x\":[0.3,-0.2,0.1,0.05,0,0]}\n"
      "{\"theta\":[0.3,-0.2,0.1,0.05,0,0]}\n"
      "{\"theta\":[0.3]}\n");
  std::ostringstream out;
  const app::EvalStreamSummary sum = app::run_eval_stream(in, out, evaluate);
  EXPECT_EQ(sum.answered, 2);
  EXPECT_EQ(sum.errors, 1);
  std::istringstream lines(out.str());
  std::string by_x, by_theta, bad;
  std::getline(lines, by_x);
  std::getline(lines, by_theta);
  std::getline(lines, bad);
  EXPECT_EQ(by_x, by_theta);
  EXPECT_EQ(json::parse(bad)["error"]["code"], "bad_request");
}

TEST(JsonCodec, ParsesQueriesAndRefusesBadFields) {
  auto ok = api::parse_control_query(
      std::string("{\"x\":[1,2,3,4,5,6],\"psi\":0.25,\"mode\":\"nearest\",\"hint\":17}"));
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok.value().x(5), 6.0);
  EXPECT_EQ(ok.value().psi, 0.25);
  EXPECT_EQ(ok.value().mode, index::LookupMode::kNearest);
  EXPECT_EQ(ok.value().hint, 17);
  auto defaults = api::parse_control_query(std::string("{\"x\":[0,0,0,0,0,0]}"));
  ASSERT_TRUE(defaults.ok());
  EXPECT_EQ(defaults.value().psi, 0.0);
  EXPECT_EQ(defaults.value().mode, index::LookupMode::kStrict);
  EXPECT_FALSE(defaults.value().hint.has_value());
  for (const char* bad :
       {"{}", "{\"x\":[0,0,0,0,0]}", "{\"x\":[0,0,0,0,0,0,0]}", "{\"x\":[0,0,0,0,0,1e999]}",
        "{\"x\":[0,0,0,0,0,0],\"psi\":\"0\"}", "{\"x\":[0,0,0,0,0,0],\"hint\":1.5}",
        "{\"x\":\"0,0,0,0,0,0\"}", "{\"x\":[0,0,0,0,0,0],\"psi\":1e999}", "null", ""}) {
    EXPECT_FALSE(api::parse_control_query(std::string(bad)).ok()) << bad;
  }
}

TEST(CliUtil, ParsesStateVectors) {
  std::string err;
  auto x = app::parse_state("1.2, -1,0.8,0,0,1e-3", &err);
  ASSERT_TRUE(x.has_value()) << err;
  EXPECT_EQ((*x)(0), 1.2);
  EXPECT_EQ((*x)(5), 1e-3);
  for (const char* bad : {"", "1,2,3", "1,2,3,4,5,6,7", "1,2,,4,5,6", "1,2,3,4,5,x",
                          "1,2,3,4,5,inf", "1,2,3,4,5,nan"}) {
    EXPECT_FALSE(app::parse_state(bad, &err).has_value()) << bad;
    EXPECT_FALSE(err.empty());
  }
}

}  // namespace
}  // namespace flatmpc
