// `flatmpc eval`: one state from the command line, or JSON lines on stdin
// answered one line each with the body HTTP would give (SPEC section 3).
#pragma once

#include <functional>
#include <iosfwd>

#include "flatmpc/api/json_codec.hpp"

namespace flatmpc::app {

// Answers one parsed query: fills the control and returns the status.
using Evaluator = std::function<index::EvalStatus(const api::ControlQuery&, index::Control*)>;

struct EvalStreamSummary {
  long long lines = 0;     // non-blank lines read
  long long answered = 0;  // lines answered with a control
  long long errors = 0;    // lines answered with an error object
};

// Reads one JSON query per line from in and writes one JSON line per query to
// out. Blank lines are skipped; a bad line gets {"error": ...} and the stream
// goes on. Lines longer than max_line_bytes are refused as bad requests.
EvalStreamSummary run_eval_stream(std::istream& in, std::ostream& out, const Evaluator& evaluate,
                                  std::size_t max_line_bytes = 1 << 20);

}  // namespace flatmpc::app
