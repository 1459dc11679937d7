#include "eval_command.hpp"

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
